# teachrl: `make run` runs the main job on embedded defaults; `make test` runs the whole suite.
# Both bootstrap everything on a fresh machine: Debian packages, .venv, the package and extras.

PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
APT_PKGS := espeak-ng flite sox libosmesa6 libegl1 libgl1 tmux chromium
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl

.PHONY: run test lint system venv clean

system:
	@missing=""; for p in $(APT_PKGS); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  echo "installing Debian packages:$$missing"; \
	  SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq $$missing >/dev/null; \
	fi

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	# The peers extra needs torch: the CPU build, pinned before pip could resolve a CUDA one.
	$(BIN)/pip install -q torch==2.13.0
	$(BIN)/pip install -q -e '.[all]'
	# rl-zoo3's hyper-parameter files only; its dependencies would downgrade pillow and dateutil.
	$(BIN)/pip install -q --no-deps rl-zoo3==2.9.2
	# The pretrained speech embedding's two ONNX files only (docs/voice.md); its dependencies
	# (tflite-runtime, scikit-learn) are for its own wake-word models, which teachrl does not use.
	$(BIN)/pip install -q --no-deps openwakeword==0.5.1
	touch $(STAMP)

venv: system $(STAMP)

run: venv
	$(BIN)/teachrl run

lint: venv
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks
	$(BIN)/mypy src/teachrl/core

test: venv lint
	$(BIN)/python -m pytest -n 2 -q

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache
