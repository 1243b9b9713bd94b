# Two commands on a fresh machine: `make demo` then `make test`.
PY := .venv/bin/python
export MUJOCO_GL ?= osmesa
export PYOPENGL_PLATFORM ?= osmesa

.PHONY: demo test sysdeps venv bench clean example

sysdeps:
	@missing=""; \
	for p in libusb-1.0-0 libosmesa6 libgl1 libgomp1; do \
	  dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  echo "installing Debian packages:$$missing"; \
	  SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
	  $$SUDO apt-get update -qq && $$SUDO apt-get install -y -qq $$missing >/dev/null; fi

.venv/.installed: pyproject.toml
	@test -x $(PY) || python3 -m venv .venv
	$(PY) -m pip install -q --upgrade pip >/dev/null 2>&1 || true
	$(PY) -m pip install -q torch==2.13.0
	$(PY) -m pip install -q -e '.[dev]'
	@touch $@

venv: sysdeps .venv/.installed

demo: venv
	.venv/bin/real2sim build assets/examples/tabletop/color.png assets/examples/tabletop/depth.png \
	  --out build/example --overwrite

test: venv
	$(PY) -m pytest tests

bench: venv
	$(PY) benchmarks/run.py

example: venv
	$(PY) scripts/make_example.py

clean:
	rm -rf build .pytest_cache
