# One entry point for set-up and commands. Every target creates the virtual environment
# (.venv, pinned dependencies from requirements.txt, the five packages in editable mode)
# when it is missing or older than requirements.txt.

PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
PKGS   := src/testbed_common src/attitude_control src/sim_plant src/testbed_drivers src/testbed_bringup
OUT    ?= out

.PHONY: run test test-quick venv scenarios bench clean help

help:
	@echo 'make run        the main job: the Fig. 6 scenario (adaptive-sliding, unknown inertia, disturbance)'
	@echo 'make test       every test (unit, property, integration over DDS, packaging, lint), 2 workers'
	@echo 'make test-quick cores, protocols, validation, lint: no DDS graph, no full runs'
	@echo 'make scenarios  all paper scenarios (Figs. 1-6, section 7, PD baseline): table, JSON, plots in $(OUT)/'
	@echo 'make bench      every benchmark: one table of the speed targets, $(OUT)/bench/results.json'
	@echo 'make venv       only create the virtual environment'

$(STAMP): requirements.txt $(foreach p,$(PKGS),$(p)/setup.cfg)
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet -r requirements.txt
	$(BIN)/python -m pip install --quiet --no-deps $(foreach p,$(PKGS),-e $(p))
	touch $(STAMP)

venv: $(STAMP)

run: $(STAMP)
	$(BIN)/testbed-main --out $(OUT)/main

scenarios: $(STAMP)
	$(BIN)/testbed-scenario config/scenarios/*.yaml --out $(OUT)/scenarios

# Two workers (pytest-xdist), each with a ROS domain of its own (conftest.py): the graph
# tests spend much of their time waiting on discovery and real time, which the other overlaps.
# Whole modules per worker, in conftest.py's order (real-time modules first, run alone).
test: $(STAMP)
	$(BIN)/python -m pytest -q -n 2 --dist loadfile --no-loadscope-reorder

test-quick: $(STAMP)
	$(BIN)/python -m pytest -q -m 'not ros and not slow'

# every benchmark in its own process, one table of every speed target (figure, same-run
# baseline, ratio, target, pass/fail), out/bench/results.json and README.md's "Measured figures";
# non-zero if a target is missed
bench: $(STAMP)
	$(BIN)/python bench/run_all.py --out $(OUT)/bench --readme README.md

clean:
	rm -rf $(OUT) build install log
