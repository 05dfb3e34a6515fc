# One entry point for set-up and commands. Every target creates the virtual environment
# (.venv, pinned dependencies from requirements.txt, the four packages in editable mode)
# when it is missing or older than requirements.txt.

PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
PKGS   := src/attitude_control src/sim_plant src/testbed_drivers src/testbed_bringup
OUT    ?= out

.PHONY: run test venv scenarios bench clean help

help:
	@echo 'make run        the main job: the Fig. 6 scenario (adaptive-sliding, unknown inertia, disturbance)'
	@echo 'make test       every test (unit, property, integration over DDS)'
	@echo 'make scenarios  all paper scenarios (Figs. 1-6, section 7, PD baseline): table, JSON, plots in $(OUT)/'
	@echo 'make bench      the benchmarks under bench/'
	@echo 'make venv       only create the virtual environment'

$(STAMP): requirements.txt $(foreach p,$(PKGS),$(p)/setup.py)
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet -r requirements.txt
	$(BIN)/python -m pip install --quiet --no-deps $(foreach p,$(PKGS),-e $(p))
	touch $(STAMP)

venv: $(STAMP)

run: $(STAMP)
	$(BIN)/testbed-main --out $(OUT)/main

scenarios: $(STAMP)
	$(BIN)/testbed-scenario config/scenarios/*.yaml --out $(OUT)/scenarios

test: $(STAMP)
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	@for b in bench/bench_*.py; do echo "== $$b"; $(BIN)/python $$b || exit 1; done

clean:
	rm -rf $(OUT) build install log
