"""Training of the HoMMI policy: config (no torch), optimizer and schedule, the loop, DDP, the CLI (``train``).

- ``config``   ``TrainConfig`` / ``AugmentConfig`` (pydantic; part of ``PolicyConfig``)
- ``data``     torch ``Dataset`` over ``hommi.data`` samples, normaliser fitting, loaders
- ``optim``    AdamW parameter groups, warm-up + cosine schedule
- ``state``    resumable training state (safetensors + JSON, no pickle)
- ``metrics``  validation: held-out loss and DDIM-sampled action errors
- ``logs``     TensorBoard event files, a JSON-lines log and a PNG of the curves
- ``ddp``      ``torchrun`` / DDP setup
- ``loop``     ``Trainer``
- ``train``    the CLI: ``python -m hommi.training.train --config tiny --data DIR --out RUN``
- ``bench``    ``make bench-train``
"""
