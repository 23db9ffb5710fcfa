# grstab: two commands on a fresh clone, `make demo` (the main job) and `make test` (the whole suite).
# Both run `make setup` first, which is idempotent and installs everything from the pinned lock files.
SHELL := /bin/bash
VENV := .venv
STAMP_VENV := $(VENV)/.grstab-setup
STAMP_WS := ros2_ws/install/.grstab-built
STAMP_NODE := tools/ts-verify/node_modules/.grstab-lock.sha256
WS_SOURCES := $(shell find gr_stability_msgs gr_sim gr_monitor ros2_ws/src/grstab -type f -not -name '*.pyc' 2>/dev/null)
RUN := . ros2_ws/env.sh &&
PYTEST_ARGS ?=

.PHONY: setup demo test bench clean

setup: $(STAMP_WS) $(STAMP_NODE)

$(STAMP_VENV): requirements.txt requirements.lock pyproject.toml tools/setup_venv.sh tools/fix_ros_wheel_paths.py
	tools/setup_venv.sh
	touch $@

$(STAMP_WS): $(STAMP_VENV) $(WS_SOURCES) tools/build_ws.sh
	tools/build_ws.sh
	touch $@

$(STAMP_NODE): tools/ts-verify/package.json tools/ts-verify/package-lock.json tools/setup_node.sh
	tools/setup_node.sh
	touch $@

demo: setup
	$(RUN) python tools/demo.py

test: setup
	$(RUN) python -m pytest $(PYTEST_ARGS)

bench: setup
	$(RUN) python bench/run_all.py

clean:
	rm -rf ros2_ws/build ros2_ws/install ros2_ws/log out tools/ts-verify/node_modules
