"""The live viewer following the stream: the model is rebuilt when the topology changes.

A scripted source stands in for the master: it moves the paper's 6-DOF arm and, after a second,
reports the 7-DOF codes (the 1-DOF module plugged in after the large joint). The stream server
publishes it at 100 Hz on 127.0.0.1; the viewer follows it and redraws. Run with ``--open`` to
keep the page at http://127.0.0.1:8080 open until Ctrl-C.
"""

from __future__ import annotations

import contextlib
import sys
import time

import modman
from modman.stream import ScriptedSource, StreamServer
from modman.viz import Viewer

keep_open = "--open" in sys.argv[1:]
source = ScriptedSource([modman.PAPER_6DOF, modman.PAPER_7DOF], switch_every_s=1.0, lag_s=0.05)
with (
    StreamServer(source, port=0) as server,
    Viewer(connect=server.address, port=8080 if keep_open else 0) as viewer,
):
    print(f"stream on {server.address}, viewer at {viewer.url}")
    seen: list[int] = []
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline and 7 not in seen:
        model = viewer.model
        if model is not None and (not seen or seen[-1] != model.dof):
            seen.append(model.dof)
            meshes = len(viewer.scene.mesh_nodes)
            print(f"viewer draws {model.codes}: {model.dof} DOF, {meshes} link-element meshes")
        time.sleep(0.05)
    assert viewer.stream is not None
    stats = viewer.stream.stats
    print(f"client: {stats.joint_frames} joint frames, {stats.lost} lost, {stats.models} models built")
    if keep_open:
        print("Ctrl-C stops")
        with contextlib.suppress(KeyboardInterrupt):
            viewer.wait()
