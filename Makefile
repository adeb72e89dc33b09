# Quick start: `make demo` and `make test`. Both create .venv when it is missing and install the
# package (editable) with the extras they need; a stamp file per extras set re-installs only when
# pyproject.toml changes.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
PIP    := $(BIN)/python -m pip

.PHONY: demo test bench clean chromium live-system

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(PIP) install --quiet --upgrade pip

# After installing, the numba kernels are compiled once (`kinetrack compile`), so that the first
# run is as fast as the next.
$(VENV)/.installed-base: pyproject.toml | $(BIN)/python
	$(PIP) install --quiet -e .
	$(BIN)/kinetrack --quiet compile
	@touch $@

$(VENV)/.installed-test: pyproject.toml | $(BIN)/python
	$(PIP) install --quiet -e ".[test,distributed,live]"
	$(BIN)/kinetrack --quiet compile
	@touch $@

# The report's browser test renders it with headless Chromium; Debian's package is installed
# when missing and apt can (root); otherwise that one test is skipped and says why.
chromium:
	@command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1 || \
	  { [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1 && \
	    { DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium >/dev/null 2>&1 || { apt-get update -q >/dev/null 2>&1 && DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium >/dev/null 2>&1; }; } ; } || \
	  echo "chromium could not be installed: the report's browser test will be skipped"

# The live tests serve streams on 127.0.0.1 with GStreamer's RTSP server and an MQTT broker
# (mosquitto), Debian's packages, installed when missing and apt can (root); otherwise those
# tests are skipped and say why.
LIVE_PACKAGES := mosquitto python3-gi gir1.2-gst-rtsp-server-1.0 gstreamer1.0-rtsp gstreamer1.0-plugins-base gstreamer1.0-plugins-good gstreamer1.0-plugins-bad
live-system:
	@{ command -v mosquitto >/dev/null 2>&1 || [ -x /usr/sbin/mosquitto ]; } && /usr/bin/python3 -c "import gi; gi.require_version('Gst', '1.0'); gi.require_version('GstRtspServer', '1.0'); from gi.repository import Gst; Gst.init(None); raise SystemExit(not Gst.ElementFactory.find('jpegparse'))" >/dev/null 2>&1 || \
	  { [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1 && \
	    { DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends $(LIVE_PACKAGES) >/dev/null 2>&1 || { apt-get update -q >/dev/null 2>&1 && DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends $(LIVE_PACKAGES) >/dev/null 2>&1; }; } ; } || \
	  echo "mosquitto or GStreamer's RTSP server could not be installed: the live tests of MQTT and RTSP will be skipped"

$(VENV)/.installed-bench: pyproject.toml | $(BIN)/python
	$(PIP) install --quiet -e ".[test,bench,distributed,live]"
	$(BIN)/kinetrack --quiet compile
	@touch $@

demo: $(VENV)/.installed-base
	$(BIN)/kinetrack demo --out results/demo

test: $(VENV)/.installed-test chromium live-system
	$(BIN)/python -m pytest

bench: $(VENV)/.installed-bench
	$(BIN)/python -m benchmarks

clean:
	rm -rf $(VENV) results .pytest_cache
