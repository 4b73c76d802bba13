# m3lab: two commands set up a fresh machine: `make demo` and `make test`.
# They install every extra (`.[all,test,bench]`), since the suite tests everything; the core alone
# (`pip install m3lab`, no compiler, no system library) is checked by `make check-wheel`.
SHELL := /bin/bash
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.m3lab-installed
SYSTEM_PACKAGES := libusb-1.0-0 libfreenect-dev chromium-headless-shell
PYTEST_FAST := -m "not slow"
DIST := dist
CORE_VENV := build/core-venv

.PHONY: demo test test-all bench system-packages install wheel check-wheel clean

# Installs the Debian packages that the extras need, only when missing: open3d (`vision`) links
# against libusb, and freenect (`kinect`) is built from source against libfreenect-dev; the
# report's browser test drives chromium-headless-shell (playwright's own download needs a host
# these machines cannot reach).
system-packages:
	@missing=""; for p in $(SYSTEM_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" != 0 ]; then echo "m3lab: missing system packages:$$missing (run as root, or: sudo apt-get install -y$$missing)" >&2; exit 2; fi; \
	  echo "installing system packages:$$missing"; \
	  apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y $$missing; \
	fi

$(PY):
	python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip

$(STAMP): pyproject.toml | system-packages $(PY)
	$(PY) -m pip install --quiet -e '.[all,test,bench]'
	touch $(STAMP)

install: system-packages $(STAMP)

# The testbed built on the simulated lab (section 6), a tile taken away at random and rebuilt (README).
demo: install
	$(VENV)/bin/m3lab demo --out demo-out/$$(date -u +%Y%m%dT%H%M%SZ)

test: install
	$(PY) -m pytest -q $(PYTEST_FAST)

test-all: install
	$(PY) -m pytest -q

bench: install
	@set -e; for f in bench/bench_*.py; do echo "== $$f"; $(PY) $$f; done

# The wheel, built in an isolated environment as a user's pip would build it.
wheel: $(PY)
	rm -rf $(DIST)
	$(PY) -m pip wheel --quiet --no-deps --wheel-dir $(DIST) .

# The core as a user gets it: the wheel alone in a fresh venv, without extras, running plan and sim.
check-wheel: wheel
	.ci/check-wheel $(DIST) $(CORE_VENV)

clean:
	rm -rf $(VENV) build $(DIST) *.egg-info
