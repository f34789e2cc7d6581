"""What `repro eval` and `repro render` check before anything imports JAX or MuJoCo: that a
run folder's kept policy is the one its run.json lists (`verify_run`), which video files a
render writes, and a MuJoCo GL backend that renders on this machine (`gl_backend`, probed in a
child process: MuJoCo reads MUJOCO_GL once, when it is first imported, so the command line
sets it from here before it imports `repro.driver.policy`).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from repro.contracts import MANIFEST, POLICY
from repro.runs.done_rule import inspect_run
from repro.runs.formats import sha256_file

GL_BACKENDS = ("egl", "osmesa", "glfw")
"""MuJoCo offscreen backends, in the order `gl_backend` tries them."""
VIDEO_SUFFIXES = (".gif", ".mp4")
"""Files `repro render` writes: a GIF (pillow) or an MP4 (imageio with ffmpeg)."""


class PolicyError(ValueError):
    """A policy file that cannot be used (missing, malformed, or not matching its config)."""


def verify_run(run_dir: str | os.PathLike) -> Path:
    """The kept policy of a complete run folder whose run.json lists it with this very
    hash (`repro eval` and `repro render` read nothing else); a PolicyError naming the
    folder's state, or the two hashes, otherwise. A policy left beside another run's
    files (an archive extracted over an older run) is refused, not evaluated."""
    run_dir = Path(run_dir)
    status = inspect_run(run_dir)
    if not status.done:
        raise PolicyError(f"{status.describe()}: only a complete run's policy is evaluated")
    path = run_dir / POLICY
    listed = status.record["files"].get(POLICY)
    if listed is None:
        raise PolicyError(f"{run_dir}/{MANIFEST} lists no {POLICY} (files: "
                          f"{', '.join(status.record['files'])})")
    if not path.is_file():
        raise PolicyError(f"{path}: missing; run.json lists it (the policy was left out of an "
                          "archive: import it, or retrain)")
    found = sha256_file(path)
    if found != listed:
        raise PolicyError(f"{path} is not the policy run.json lists ({found} != {listed}): "
                          "it belongs to another run; import the run's own, or retrain")
    return path


def gl_backend(candidates=GL_BACKENDS, timeout: float = 60.0) -> str | None:
    """A MuJoCo GL backend that renders on this machine, or None.

    MUJOCO_GL, when set, is the only candidate. Each is tried in a child process (a failed
    GL initialisation can abort the process that tried it).
    """
    if os.environ.get("MUJOCO_GL"):
        candidates = (os.environ["MUJOCO_GL"],)
    probe = (
        "import mujoco\n"
        "m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size=\".1\"/></worldbody></mujoco>')\n"
        "d = mujoco.MjData(m)\n"
        "with mujoco.Renderer(m, 8, 8) as r:\n"
        "    r.update_scene(d)\n"
        "    assert r.render().shape == (8, 8, 3)\n"
    )
    for name in candidates:
        env = {**os.environ, "MUJOCO_GL": name}
        if name in ("egl", "osmesa"):
            env.setdefault("PYOPENGL_PLATFORM", name)
        try:
            done = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True,
                                  timeout=timeout)
        except subprocess.TimeoutExpired:
            continue
        if done.returncode == 0:
            return name
    return None
