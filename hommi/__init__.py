"""The HoMMI cross-embodiment hand-eye policy as a library: representation, network, checkpoints, data, training.

The library opens no zenoh session and imports no ``services.*`` (``make lint`` checks it); the policy server's
``services/policy_server/backends/hommi.py`` is a thin adapter over it.

Module map:

- ``config``          pydantic configs and the named presets (``hommi``, ``tiny``, baselines, ablation)
- ``representation/`` numpy only, so data-loading workers and tools use it without torch:
  - ``model_layout``    the model-frame action / proprioception vector layouts of each config
  - ``frames``          odometry <-> latest-left-gripper frame conversions
  - ``fps``             deterministic farthest point sampling
  - ``head_points``     head pointmap -> gripper-frame points, arm mask, token selection
  - ``gaze``            look-at points for the wire (held gaze, head pose -> look-at)
  - ``validation``      checks an ObservationWindow against a model's obs_spec
  - ``model_inputs``    ObservationWindow / odometry-frame samples -> model inputs and back
- ``model/``          torch:
  - ``normalizer``      range / identity normalizer, fitted on training data, JSON round trip
  - ``encoding``        sinusoidal 3D point and diffusion-timestep encodings
  - ``vision``          the shared DINOv3 ViT-B/16 encoder (timm) and image preprocessing
  - ``dinov3_weights``  local DINOv3 weight files (Meta .pth layout or timm safetensors), never a hub
  - ``attention_pool``  masked attention pooling of the head's 3D tokens
  - ``obs_encoder``     per-step observation embedding (wrists, head, proprioception), T_o steps concatenated
  - ``dit``             the DiT noise-prediction network with adaLN-Zero conditioning
  - ``ddim``            DDPM training / DDIM sampling schedule (parity-tested against diffusers)
  - ``policy``          ``HommiPolicy``: ``compute_loss(batch)`` for training, ``sample(...)`` for inference
  - ``ema``             exponential moving average of weights (UMI schedule)
  - ``augment``         image augmentation inside the policy (train crops / jitter, the eval crop)
- ``data/``           numpy + zarr, no torch: the one dataset format
  - ``episode``         ``Episode`` / ``Steps`` / ``EpisodeMeta`` (what every origin becomes), validation
  - ``store``           ``DatasetWriter`` (atomic) and ``Dataset`` (validated reader), codecs
  - ``layouts``         our layout and the authors' ``dataset.zarr.zip``
  - ``conventions``     every human (iPhone / UMI) -> robot frame change, 6D orders, the authors' action order
  - ``iphone/``         the iPhUMI recording format: ``layout`` (names, JSON), ``reader`` (checks), ``video``
                        (PyAV), ``tags`` (finger-tag widths), ``discover``, ``writer`` + ``synthetic`` (the same
                        layout written: fixtures, bench, simulated humans)
  - ``ingest/``         recordings -> checked episodes -> dataset (``python -m hommi.data.ingest``, README.md there)
  - ``sampler``         observation / action indices, the action index convention, episode split
  - ``samples``         dataset steps -> model inputs through ``representation`` (``TrainingSet``)
  - ``synthetic``       synthetic episodes
- ``training/``       ``config`` (``TrainConfig``), ``optim``, ``state``, ``metrics``, ``logs``, ``ddp``, ``loop``
                      (``Trainer``), ``train`` (CLI), ``bench``
- ``evaluation/``     ``offline`` (held-out action error of a checkpoint)
- ``checkpoint``      safetensors + JSON checkpoints, config-mismatch refusal
- ``runner``          device / bf16 autocast / torch.compile / CUDA-graph execution of one inference
- ``synthetic``       synthetic observation windows and training samples (tests, bench, end-to-end)
- ``make_checkpoint`` CLI: random-init checkpoint (``python -m hommi.make_checkpoint``)

The serving latency benchmark is ``python -m services.policy_server.bench`` (it measures the backend adapter).
"""
