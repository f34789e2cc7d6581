"""What `repro eval` and `repro render` check before anything imports JAX or MuJoCo, besides
the run folder's kept policy (`repro.runs.folder.RunFolder.kept_policy`): which video files a
render writes, and a MuJoCo GL backend that renders on this machine (`gl_backend`, probed in a
child process: MuJoCo reads MUJOCO_GL once, when it is first imported, so the command line
sets it from here before it imports `repro.driver.policy`).
"""

from __future__ import annotations

import os
import subprocess
import sys

GL_BACKENDS = ("egl", "osmesa", "glfw")
"""MuJoCo offscreen backends, in the order `gl_backend` tries them."""
VIDEO_SUFFIXES = (".gif", ".mp4")
"""Files `repro render` writes: a GIF (pillow) or an MP4 (imageio with ffmpeg)."""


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
