# The README's two commands: `make run` (the main job) and `make test` (the test suite).
# Both create .venv from requirements.txt on first use, so a fresh machine needs nothing else.

PYTHON  ?= python3
VENV    ?= .venv
PY      := $(VENV)/bin/python
STAMP   := $(VENV)/.requirements-installed
# tf2_msgs and rocker_bogie_sim_msgs built into the venv (interfaces/build.py; skipped, and said
# so, where no compiler or cmake is found: then it is tried again on the next make).
IFACES  := $(VENV)/.interfaces-built

# DDS stays on loopback for every process started from here (tests, demos, CI).
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
# A domain of its own for each make invocation; the test session re-picks a free one
# through ros-jazzy-domain-coordinator (see test/conftest.py).
export ROS_DOMAIN_ID ?= $(shell echo $$(( ($$$$ % 100) + 101 )))

# The mission: simulator + path planner + traversability as three processes on the default
# terrain (hill_ahead), one goal, a JSON summary when the rover arrives.
RUN_ARGS ?= --terrain hill_ahead --real-time-factor 20
PYTEST_ARGS ?=

.PHONY: run test test-fast test-stress lint venv compiled bench clean sample-bag docs-figures lockstep-matrix

$(STAMP): requirements.txt setup.py
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r requirements.txt
	$(PY) -m pip install --quiet --no-deps -e .
	touch $(STAMP)

$(IFACES): $(STAMP) interfaces/build.py $(wildcard interfaces/*/CMakeLists.txt interfaces/*/package.xml \
		interfaces/*/msg/*.msg msg_defs/*.msg)
	$(PY) interfaces/build.py --prefix $(VENV) --stamp $@

venv: $(STAMP) $(IFACES)

# The model's kernels compiled (about a minute on two cores after an install or an edit of
# model/; a second when cached in ~/.cache/rocker_bogie_sim), so no node sits compiling.
compiled: venv
	$(VENV)/bin/rocker_bogie compile

run: compiled
	$(VENV)/bin/mission $(RUN_ARGS)

# The lint gate (ruff, configured in pyproject.toml): a violation fails `make test` before pytest.
lint: venv
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

# The suite on both cores (pytest-xdist; a file's tests stay on one worker, which keeps a
# file's fixtures and started processes together).
TEST_WORKERS ?= 2
test: lint compiled
	$(PY) -m pytest -n $(TEST_WORKERS) --dist loadfile $(PYTEST_ARGS)

# The edit-test loop: everything but the tests that start processes or build with colcon
# (marked slow; CI runs them all).
test-fast: lint compiled
	$(PY) -m pytest -n $(TEST_WORKERS) --dist loadfile -m "not slow" $(PYTEST_ARGS)

# The suite again and again, runs 2 and 4 with both cores busy with another process: every
# test that ever failed, with the runs (JSON). STRESS_ARGS=--runs 3 ...
STRESS_ARGS ?=
test-stress: compiled
	$(PY) scripts/test_stress.py $(STRESS_ARGS) -n $(TEST_WORKERS) --dist loadfile

# Re-record bags/default_mission: the default mission with the simulator's physics record.
sample-bag: compiled
	rm -rf bags/default_mission
	$(VENV)/bin/mission --real-time-factor 20 --bag bags/default_mission \
		--simulator-param publish_rate:=10.0 --simulator-param telemetry_rate:=2.0
	$(VENV)/bin/rocker_bogie bag check bags/default_mission > /dev/null

bench: compiled
	@for b in benchmarks/*.py; do $(PY) $$b; done

# The lockstep determinism matrix (about 15 minutes): three missions at 20x, 200x and max, three
# runs each, one under load, summaries and bags compared; rendered into docs/performance.md.
lockstep-matrix: compiled
	$(PY) benchmarks/lockstep.py --bags > docs/figures/lockstep_matrix.json
	$(PY) scripts/docs_figures.py --docs-only

# docs/performance.md, docs/validation.md and docs/figures/ measured and drawn again (about 3 min
# on two cores, 100 s of it a cold compile; DOCS_FIGURES_ARGS=--skip-cold-start leaves that out).
DOCS_FIGURES_ARGS ?=
docs-figures: compiled
	$(PY) scripts/docs_figures.py $(DOCS_FIGURES_ARGS)

clean:
	rm -rf $(VENV) build install log .pytest_cache
