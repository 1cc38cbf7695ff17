"""Time `codec.refine.refine` against pydelatin, per metric, and its peak memory.

Usage::

    python tools/profile_refine.py speed     # ratios to pydelatin, several sizes
    python tools/profile_refine.py metrics   # every metric against MAE, camera 5%
    python tools/profile_refine.py memory    # peak RSS of 4096x4096 at 1%, in a subprocess
    python tools/profile_refine.py compile   # cold JIT compile of encode + decode

The machine may be shared, so every comparison is the best of several runs, measured
in the same process, and reported as a ratio.
"""
import os
import shutil
import subprocess
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)


def _images():
    from skimage import color, data
    camera = data.camera()
    retina = (color.rgb2gray(data.retina()) * 255).round().astype(np.uint8)
    return {"camera": camera, "retina": retina, "camera4096": np.tile(camera, (8, 8))}


def _best(fn, repeat):
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def speed(repeat=5):
    from pydelatin import Delatin

    from codec.refine import refine
    images = _images()
    cases = [("camera", 0.01), ("camera", 0.05), ("retina", 0.01), ("retina", 0.05),
             ("camera4096", 0.01)]
    refine(images["camera"][:64, :64], "MAE", density=0.05)  # compile outside the timing
    for name, density in cases:
        img = images[name]
        n = int(round(density * img.size))
        fimg = img.astype(float)
        reps = 2 if img.size > 4e6 else repeat
        ours = _best(lambda: refine(img, "MAE", density=density), reps)
        theirs = _best(lambda: Delatin(fimg, max_triangles=2 * n), reps)
        print(f"{name:11s} {density:4.0%}  ours {ours:7.3f} s  pydelatin {theirs:7.3f} s  "
              f"ratio {ours / theirs:5.2f}", flush=True)


def per_metric(repeat=3):
    from codec import metrics
    from codec.refine import refine
    img = _images()["camera"]
    for name in metrics.METRICS:
        refine(img[:64, :64], name, density=0.05)
    base = _best(lambda: refine(img, "MAE", density=0.05), repeat)
    for name in metrics.METRICS:
        t = _best(lambda: refine(img, name, density=0.05), repeat)
        print(f"{name:6s} {t:6.3f} s  {t / base:5.2f} x MAE", flush=True)


def memory():
    code = ("import resource, sys; sys.path.insert(0, %r); import numpy as np; "
            "from skimage import data; from codec.refine import refine; "
            "img = np.tile(data.camera(), (8, 8)); refine(img, 'MAE', density=0.01); "
            "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)" % ROOT)
    print(f"peak RSS 4096x4096 at 1%: {_run_last_number(code):.0f} MB")


def compile_time():
    shutil.rmtree(os.path.join(ROOT, "codec", "__pycache__"), ignore_errors=True)
    code = ("import sys, time; sys.path.insert(0, %r); t = time.perf_counter(); "
            "import numpy as np, codec; "
            "img = (np.arange(48 * 40).reshape(48, 40) %% 251).astype(np.uint8); "
            "codec.decode(codec.encode(img, density=0.1)); "
            "print(time.perf_counter() - t)" % ROOT)
    print(f"cold encode + decode (compile): {_run_last_number(code):.1f} s")


def _run_last_number(code):
    """Run ``code`` in a fresh interpreter; the last number it prints."""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    return float(out.stdout.split()[-1])


if __name__ == "__main__":
    what = sys.argv[1] if len(sys.argv) > 1 else "speed"
    {"speed": speed, "metrics": per_metric, "memory": memory,
     "compile": compile_time}[what]()
