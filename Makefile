# HoMMI runtime. `make up` runs the whole pipeline in simulation; `make test` runs the test suite.
# Both create and update the virtualenv themselves.

VENV      ?= .venv
PY        := $(VENV)/bin/python
STAMP     := $(VENV)/.installed-stamp
CONFIG    ?= deploy/sim.yaml
DURATION  ?=
SET       ?=
PYTEST_ARGS ?=
FILE      ?=
VIZ       ?=
DATASET   ?=
EPISODE   ?= 0
VIZ_ARGS  ?=
POLICY    ?= expert
SCENE     ?= laundry
N         ?= 20
EVAL_ARGS ?=
BASE_PYTHON ?= python3

.PHONY: venv up eval test test-fast lint format bench bench-codec bench-sim bench-wbc bench-wbc-sim bench-bridge bench-policy \
        bench-record bench-train bench-ingest bench-cameras ingest demos record replay info router train certs soak viz clean

$(STAMP): pyproject.toml
	@test -x $(PY) || $(BASE_PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	# torch/torchvision first, pinned to the builds this machine keeps on disk (no multi-GB download).
	$(PY) -m pip install -q torch==2.14.1 torchvision==0.29.1
	$(PY) -m pip install -q -e ".[dev,policy,data,train,record,bench,cameras,net,robot,viz]"
	# openpi-client only for the transport baseline of bench-bridge; it pins numpy<2, its codec does not need it.
	$(PY) -m pip install -q --no-deps "openpi-client==0.1.2"
	@touch $(STAMP)

venv: $(STAMP)

## The whole pipeline in simulation: router, sim, wbc, exec_bridge, policy_server (Ctrl-C stops all).
## `make up DURATION=30` runs 30 s of sim time and prints a JSON summary as the last line.
## `make up VIZ=1` also starts the live viewer (it prints the address to open in a browser).
up: venv
	MUJOCO_GL=egl $(PY) -m deploy.launch --config $(CONFIG) $(if $(DURATION),--duration $(DURATION)) \
		$(if $(VIZ),--with viz) $(foreach s,$(SET),--set $(s))

## Closed-loop evaluation: N seeded lockstep episodes (results.json/.md/.png in eval_out/<policy>_<scene>).
## `make eval POLICY=/path/ckpt EVAL_ARGS="--policy-config rgb_only" SCENE=delivery N=20`
eval: venv
	MUJOCO_GL=egl $(PY) -m tools.evaluate --policy $(POLICY) --scene $(SCENE) --episodes $(N) $(EVAL_ARGS)

test: venv
	MUJOCO_GL=egl $(PY) -m pytest $(PYTEST_ARGS)

test-fast: venv
	MUJOCO_GL=egl $(PY) -m pytest -m "not integration" $(PYTEST_ARGS)

lint: venv
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .
	$(VENV)/bin/lint-imports --no-cache  # layers: common <- hommi, recording <- services, deploy (pyproject.toml)

format: venv
	$(PY) -m ruff check --fix .
	$(PY) -m ruff format .

## Benchmarks print one JSON object per line on stdout.
bench: bench-codec bench-sim bench-wbc bench-bridge bench-policy bench-record bench-train bench-ingest bench-cameras

bench-codec: venv
	@$(PY) -m common.bench_codec

bench-sim: venv
	@MUJOCO_GL=egl $(PY) -m services.sim.bench

bench-wbc: venv
	@$(PY) -m services.wbc.bench

## The WBC bench with its loop closed around the physics sim (tools/: it needs both services)
bench-wbc-sim: venv
	@$(PY) -m tools.bench_wbc_on_sim

bench-bridge: venv
	@$(PY) -m services.exec_bridge.bench

bench-policy: venv
	@$(PY) -m services.policy_server.bench

bench-record: venv
	@MUJOCO_GL=egl $(PY) -m services.recorder.bench $(BENCH_ARGS)

bench-ingest: venv
	@$(PY) -m hommi.data.ingest.bench $(BENCH_ARGS)

## Human demonstrations / robot runs -> dataset: `make ingest SRC=<iPhUMI export folder | run.mcap> OUT=<dataset.zarr>`
## [ARGS="--set qa.max_speed_m_s=4"]; report in <OUT>.report/ (hommi/data/ingest/README.md).
ingest: venv
	@test -n "$(SRC)" -a "$(origin OUT)" != "file" || { echo "usage: make ingest SRC=<export folder or run.mcap> OUT=<dataset.zarr>" >&2; exit 2; }
	$(PY) -m hommi.data.ingest "$(SRC)" "$(OUT)" $(ARGS)

bench-train: venv
	@$(PY) -m hommi.training.bench

## Train a policy: `make train CONFIG=tiny DATA=data.zarr OUT=runs/x [SET="train.epochs=50"] [ARGS=--resume]`.
## CONFIG is a preset (hommi, tiny, ...) or a YAML file; DATA may list several datasets (comma-separated).
## Multi-GPU: `torchrun --nproc_per_node=8 -m hommi.training.train ...` (same arguments).
TRAIN_CONFIG = $(if $(filter deploy/%,$(CONFIG)),hommi,$(CONFIG))
OUT ?= runs/$(notdir $(basename $(TRAIN_CONFIG)))
train: venv
	@test -n "$(DATA)" || (echo "usage: make train CONFIG=hommi DATA=data.zarr [OUT=runs/x] [SET=...] [ARGS=...]" >&2; exit 2)
	$(PY) -m hommi.training.train --config $(TRAIN_CONFIG) --data $(DATA) --out $(OUT) \
		$(foreach s,$(SET),--set $(s)) $(ARGS)

## Simulated human demonstrations in the iPhone layout (simhuman/README.md):
## `make demos SCENE=laundry N=50 OUT=<export folder>` [SEED0=0] [WORKERS=2] [ARGS="--set record.depth_on=all"]
## (SCENE and N are shared with `make eval`: default laundry, 20)
SEED0   ?= 0
WORKERS ?= 1
demos: venv
	@test "$(origin OUT)" != "file" || { echo "usage: make demos SCENE=laundry N=50 OUT=<export folder>" >&2; exit 2; }
	MUJOCO_GL=egl $(PY) -m tools.demos --scene $(SCENE) --n $(N) --seed0 $(SEED0) --workers $(WORKERS) --out "$(OUT)" $(ARGS)

bench-cameras: venv
	@$(PY) -m services.drivers.cameras.bench

record: venv
	$(PY) -m services.recorder.record --config $(CONFIG) $(if $(FILE),--out $(FILE))

replay: venv
	@test -n "$(FILE)" || (echo "usage: make replay FILE=run.mcap" >&2; exit 2)
	$(PY) -m services.recorder.replay --config $(CONFIG) $(FILE)

info: venv
	@test -n "$(FILE)" || (echo "usage: make info FILE=run.mcap" >&2; exit 2)
	$(PY) -m recording.info $(FILE)

## See it (rerun, served to a browser; the address is printed):
##   make viz                          the running pipeline (a router and services already up: `make up`)
##   make viz FILE=run.mcap            a recording, scrubbable on its robot-time timeline
##   make viz DATASET=d.zarr.zip EPISODE=3   a dataset episode
## VIZ_ARGS="--save out.rrd" writes a rerun file instead of serving (FILE, DATASET).
viz: venv
	@if [ -n "$(FILE)" ]; then $(PY) -m tools.viz --file $(FILE) $(VIZ_ARGS); \
	elif [ -n "$(DATASET)" ]; then $(PY) -m tools.viz --dataset $(DATASET) --episode $(EPISODE) $(VIZ_ARGS); \
	else MUJOCO_GL=egl $(PY) -m services.viz --config $(CONFIG) $(VIZ_ARGS); fi

router: venv
	$(PY) -m deploy.router --config $(CONFIG)

## Development CA + one mTLS certificate per service into certs/ (git-ignored); ROUTER_HOST="192.0.2.10 robot.lan"
## adds the names the GPU box dials. RENEW=1 re-issues every certificate from the same CA (rotation).
ROUTER_HOST ?=
RENEW ?=
certs: venv
	$(PY) -m deploy.certs --out certs $(foreach h,$(ROUTER_HOST),--router-host $(h)) $(if $(RENEW),--renew)
	$(PY) -m deploy.certs --out certs --check

## Soak: the one-host pipeline in real time with periodic faults; prints a JSON summary (`make soak DURATION=600`).
SOAK_ARGS ?=
soak: venv
	MUJOCO_GL=egl $(PY) -m deploy.soak --config $(CONFIG) --duration $(or $(DURATION),600) $(SOAK_ARGS)

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
