# Two commands from a fresh clone: `make demo` and `make test`. Both create the
# pinned .venv first (bpy 5.0.1 needs CPython 3.11).
PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: venv native demo test test-all test-slow bench bench-slow trade trade-bounces sample-scene validate-manifest package clean viewer viewer-shots

venv: $(STAMP) native

# The optional compiled packet loop of the bake's shadow rays (shprt_addon/raytrace/packet_occlusion.py).
# Without a C compiler it is skipped with one line, and the bake uses embreex's own ray loop
# (the same answers, bit for bit, a little slower).
NATIVE_SOURCE := shprt_addon/raytrace/native/occlusion_packets.c
NATIVE_LIBRARY := shprt_addon/raytrace/native/libshprt_occlusion.so

native:
	@if command -v $(CC) >/dev/null 2>&1; then $(MAKE) -s --no-print-directory $(NATIVE_LIBRARY); \
	else echo "make: no C compiler ($(CC)), so the optional packet loop is not built: the bake uses embreex's ray loop"; fi

$(NATIVE_LIBRARY): $(NATIVE_SOURCE)
	@$(CC) -O2 -shared -fPIC -o $@.tmp $< && mv $@.tmp $@ && echo "make: built $@" \
	|| { rm -f $@.tmp; echo "make: $(CC) could not build $@: the bake uses embreex's ray loop"; }

$(STAMP): requirements.txt
	@command -v $(PYTHON) >/dev/null || { echo "make: $(PYTHON) not found (bpy 5.0.1 needs CPython 3.11); set PYTHON=..." >&2; exit 1; }
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r requirements.txt
	touch $(STAMP)

# The main job on the bundled sample scene; outputs go to out/.
demo: venv native
	@mkdir -p out
	$(PY) -m shprt_addon project-env --scene sample_scenes/shprt_sample.blend \
	    --json out/sample_light.json --preview out/sample_light.png
	$(PY) -m shprt_addon bake sample_scenes/shprt_sample.blend --rays 256 \
	    --save out/sample_baked.blend --report out/sample_bake_report.json
	$(PY) -m shprt_addon render-preview out/sample_baked.blend --out out/sample_prt.png
	@echo "demo: wrote out/sample_light.json, out/sample_light.png (environment | 9-coefficient radiance | irradiance/pi),"
	@echo "      out/sample_baked.blend (SHPRT_T0..T2, SHPRT_AO on every mesh), out/sample_bake_report.json"
	@echo "      and out/sample_prt.png (Cycles render of the PRT shading E/pi x grey, through the SHPRT Preview node group)"

# The fast default suite (what CI runs).
test: venv native
	$(PY) -m pytest -q -m "not slow" tests

test-slow: venv
	$(PY) -m pytest -q -m slow tests

test-all: venv
	$(PY) -m pytest -q tests

bench: venv
	$(PY) benchmarks/bench_projection.py
	$(PY) benchmarks/bench_bake_vs_embree.py
	$(PY) benchmarks/compare_samplers.py

trade: venv
	$(PY) -m pip install --quiet -r requirements-bench.txt
	$(PY) benchmarks/trade.py

# The trade's bounces axis (issue 14): Cycles' 8-bounce diffuse light, ~15 minutes on 2 cores.
trade-bounces: venv
	$(PY) benchmarks/trade_bounces.py

bench-slow: venv
	$(PY) benchmarks/bench_bake_vs_cycles_ao.py
	$(PY) benchmarks/bench_bake_million.py
	$(PY) benchmarks/bench_fit_million.py

sample-scene: venv
	$(PY) sample_scenes/build_sample_scene.py

validate-manifest: venv
	$(PY) tools/stage_extension.py build/extension >/dev/null
	$(PY) $(VENV)/lib/python3.11/site-packages/bpy/5.0/scripts/addons_core/bl_pkg/cli/blender_ext.py \
	    validate build/extension \
	    --valid-tags $(VENV)/lib/python3.11/site-packages/bpy/5.0/scripts/modules/_bpy_internal/extensions/tags.py

# One zip per platform in dist/, each with its embreex wheel (downloaded once into
# build/wheel-cache/; later runs work offline). Install one with Edit > Preferences >
# Get Extensions > Install from Disk.
package: venv
	$(PY) tools/build_extension.py --output-dir dist

# The three.js viewer (viewer/): three from the npm registry as viewer/package-lock.json pins it,
# a sample glb in out/viewer/, and the repository root served on http://localhost:8000
# (the page fetches the add-on's GLSL decoders from ../shprt_addon/shaders/). Ctrl-C stops it.
viewer/node_modules/.package-lock.json: viewer/package-lock.json
	cd viewer && npm ci --no-audit --no-fund
	touch $@

out/viewer/sample_M2.glb: | venv
	$(PY) -m shprt_addon bake sample_scenes/shprt_sample.blend --method M2 --gltf $@

viewer: viewer/node_modules/.package-lock.json out/viewer/sample_M2.glb
	@echo "viewer: open http://localhost:8000/viewer/?file=../out/viewer/sample_M2.glb"
	$(PY) -m http.server 8000 --bind 127.0.0.1

# The README's pictures: the viewer's screenshot of the sample scene and Cycles' render of the
# same bake from the same camera (tests/blender/test_viewer_screenshot.py writes them).
viewer-shots: venv
	SHPRT_VIEWER_SHOTS=docs $(PY) -m pytest -q tests/blender/test_viewer_screenshot.py

clean:
	rm -rf out build dist .pytest_cache $(NATIVE_LIBRARY)
