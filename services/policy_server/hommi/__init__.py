"""The HoMMI cross-embodiment hand-eye policy: representation, network, checkpoints and the serving backend.

Module map (torch is imported only by the network, checkpoint and backend modules; the representation
modules are numpy-only so data-loading workers and tests can use them without a GPU):

- ``config``          pydantic configs and the named presets (``hommi``, ``tiny``, baselines, ablation)
- ``model_layout``    the model-frame action / proprioception vector layouts of each config
- ``frames``          odometry <-> latest-left-gripper frame conversions (numpy)
- ``fps``             deterministic farthest point sampling (numpy)
- ``head_points``     head pointmap -> gripper-frame points, arm mask, token selection (numpy)
- ``gaze``            look-at points for the wire (held gaze, head pose -> look-at) (numpy)
- ``representation``  ObservationWindow / odometry-frame samples -> model inputs and back (numpy)
- ``normalizer``      range / identity normalizer, fitted on training data, JSON round trip
- ``encoding``        sinusoidal 3D point and diffusion-timestep encodings (torch)
- ``vision``          the shared DINOv3 ViT-B/16 encoder (timm) and image preprocessing
- ``dinov3_weights``  local DINOv3 weight files (Meta .pth layout or timm safetensors), never a hub
- ``attention_pool``  masked attention pooling of the head's 3D tokens
- ``obs_encoder``     per-step observation embedding (wrists, head, proprioception), T_o steps concatenated
- ``dit``             the DiT noise-prediction network with adaLN-Zero conditioning
- ``ddim``            DDPM training / DDIM sampling schedule (parity-tested against diffusers)
- ``policy``          ``HommiPolicy``: ``compute_loss(batch)`` for training, ``sample(...)`` for inference
- ``ema``             exponential moving average of weights (UMI schedule)
- ``checkpoint``      safetensors + JSON checkpoints, config-mismatch refusal
- ``runner``          device / bf16 autocast / torch.compile / CUDA-graph execution of one inference
- ``backend``         ``make_backend(options)``: the policy_server backend
- ``synthetic``       synthetic observation windows and training samples (tests, bench, end-to-end)
- ``make_checkpoint`` CLI: random-init checkpoint (``python -m services.policy_server.hommi.make_checkpoint``)
- ``bench``           CLI: latency benchmark (``python -m services.policy_server.hommi.bench``)
"""
