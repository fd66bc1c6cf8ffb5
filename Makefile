# The README's two commands: `make run` (the main job) and `make test` (the test suite).
# Both create .venv from requirements.txt on first use, so a fresh machine needs nothing else.

PYTHON  ?= python3
VENV    ?= .venv
PY      := $(VENV)/bin/python
STAMP   := $(VENV)/.requirements-installed

# DDS stays on loopback for every process started from here (tests, demos, CI).
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
# A domain of its own for each make invocation; the test session re-picks a free one
# through ros-jazzy-domain-coordinator (see test/conftest.py).
export ROS_DOMAIN_ID ?= $(shell echo $$(( ($$$$ % 100) + 101 )))

# The mission: simulator + path planner + traversability as three processes on the default
# terrain (hill_ahead), one goal, a JSON summary when the rover arrives.
RUN_ARGS ?= --terrain hill_ahead --real-time-factor 20
PYTEST_ARGS ?=

.PHONY: run test venv bench clean sample-bag

$(STAMP): requirements.txt setup.py
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r requirements.txt
	$(PY) -m pip install --quiet --no-deps -e .
	touch $(STAMP)

venv: $(STAMP)

run: $(STAMP)
	$(VENV)/bin/mission $(RUN_ARGS)

test: $(STAMP)
	$(PY) -m pytest $(PYTEST_ARGS)

# Re-record bags/default_mission: the default mission with the simulator's physics record.
sample-bag: $(STAMP)
	rm -rf bags/default_mission
	$(VENV)/bin/mission --real-time-factor 20 --bag bags/default_mission \
		--simulator-param publish_rate:=10.0 --simulator-param telemetry_rate:=2.0
	$(VENV)/bin/rocker_bogie bag check bags/default_mission > /dev/null

bench: $(STAMP)
	@for b in benchmarks/*.py; do $(PY) $$b; done

clean:
	rm -rf $(VENV) build install log .pytest_cache
