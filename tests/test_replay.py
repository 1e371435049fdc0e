"""The replay: one offline meshcat page, a tidy export, and a real headless browser.

The browser tests open the exported pages in Debian's chromium (installed by ``.ci/run``),
headless, with WebGL on SwiftShader. A script added to a copy of each page waits until
every scene command has run, pauses the animation, and for each state seeks it to a time,
hides some objects and renders one tile; it then paints an 8-pixel magenta square into the
top-left corner, which proves that the tiles were made after all that, and writes them into
the page as one PNG, which ``--dump-dom`` prints. The tiles are compared pixel by pixel.
The page as exported, untouched, is screenshotted with its network log.

Why not a screenshot of the tiles: ``--screenshot`` needs the compositor to produce a frame
after the ``--virtual-time-budget`` runs out, and after the UR5 tiles (seven SwiftShader
renders and read-backs in one task, on a 1920x1440 page) chromium often never produced it
and idled until killed: the 180 s timeouts of issue 15, in 1 of 9 runs alone and in 12 of 31
beside a second chromium (the page as exported, a TILE-sized screenshot, never hung).
``--dump-dom`` needs no frame: no hang in the 40-odd runs since.
"""

from __future__ import annotations

import base64
import json
import os
import re
import shlex
import shutil
import signal
import socket
import subprocess
import sys
import time
import types
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import umsgpack

import dpct
from dpct.output.replay import FPS, replay

from conftest import EXAMPLES

CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--enable-unsafe-swiftshader",
    "--use-angle=swiftshader",
    "--disable-gpu",
    "--no-first-run",
    "--disable-background-networking",
    "--host-resolver-rules=MAP * ~NOTFOUND",
)
#: Size of one render [px], and renders per row of the tiles' image.
TILE, COLS = (640, 480), 3
#: Virtual time [ms] that chromium gives a page: the page as exported plays its animation
#: (3 s at most here) in it; the tiles are made by about 3.5 s in any run measured, and
#: waiting costs no real time once they are.
BUDGET = {"as_exported": 4000, "tiles": 30000}
#: Real time [s] one chromium run may take (the project sets no pytest timeout). A run takes
#: 3-15 s on 2 cores; this is well above that and well below CI's patience.
CHROMIUM_TIMEOUT = 120
#: A pixel has changed if one of its channels moved by more than this (of 255).
CHANGED = 30
MARKER = (255, 0, 255)
VIEWER_LINE = 'var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));'


# ------------------------------------------------------------------ fixtures


@pytest.fixture(scope="module")
def plans():
    return {
        name: dpct.plan(dpct.Scenario.from_toml(EXAMPLES / f"{name}.toml"))
        for name in ("paper_case1", "ur5_tool_down")
    }


@pytest.fixture(scope="module")
def pages(plans, tmp_path_factory):
    """Each plan exported once; the export info by scenario name."""
    out = tmp_path_factory.mktemp("replay")
    return {name: replay(plan, out / f"{name}.html") for name, plan in plans.items()}


# ------------------------------------------------------------------ helpers


def commands(html: str) -> list[dict]:
    """The meshcat commands packed into a static page, decoded."""
    blobs = re.findall(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)', html)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def animation(html: str) -> dict[str, dict[str, np.ndarray]]:
    """The page's animation: for each path, its keyframe times and values by property."""
    (cmd,) = [c for c in commands(html) if c["type"] == "set_animation"]
    tracks = {}
    for item in cmd["animations"]:
        clip = item["clip"]
        assert clip["fps"] == FPS
        tracks[item["path"]] = {
            track["name"]: np.array([[k["time"], *k["value"]] for k in track["keys"]])
            for track in clip["tracks"]
        }
    return tracks


def objects(html: str) -> set[str]:
    return {c["path"] for c in commands(html) if c["type"] == "set_object"}


class NetworkSpy:
    """Records every process started, and every socket made, bound or listened on.

    Python's sockets (tornado's, meshcat's web server) and zmq's, which are made in C but
    through ``zmq.Context.socket``.
    """

    def __init__(self, monkeypatch):
        import zmq

        self.calls: list[str] = []

        def spy(name, original):
            def recorded(*args, **kwargs):
                self.calls.append(name)
                return original(*args, **kwargs)

            return recorded

        for owner, name in (
            (subprocess.Popen, "__init__"),
            (socket.socket, "__init__"),
            (socket.socket, "bind"),
            (socket.socket, "listen"),
            (zmq.Context, "socket"),
        ):
            original = getattr(owner, name)
            monkeypatch.setattr(owner, name, spy(f"{owner.__name__}.{name}", original))


def placements_at(robot, q) -> dict[str, np.ndarray]:
    """Each visual's world position at joints q [m], by meshcat path."""
    model = robot.model
    visuals = pin.buildGeomFromUrdf(
        model, str(robot.urdf), pin.GeometryType.VISUAL, None, list(robot.package_dirs)
    )
    data, geom_data = model.createData(), visuals.createData()
    pin.forwardKinematics(model, data, np.asarray(q, dtype=float))
    pin.updateGeometryPlacements(model, data, visuals, geom_data)
    return {
        f"/meshcat/robot/{g.name}": geom_data.oMg[i].translation.copy()
        for i, g in enumerate(visuals.geometryObjects)
    }


# ------------------------------------------------------------------ the page


def test_page_is_one_offline_file(pages):
    for name, info in pages.items():
        html = info.path.read_text(encoding="utf-8")
        assert info.size == info.path.stat().st_size > 100_000, name
        assert html.lstrip().startswith("<!DOCTYPE html>")
        # Nothing is fetched from anywhere: the markup outside the scripts has no tags
        # that load, the scripts no remote URL to load, and every command is a data: URL.
        markup = re.sub(r"(?is)<script\b[^>]*>.*?</script>", "", html)
        assert set(re.findall(r"<\s*(\w+)", markup)) <= {
            "html",
            "head",
            "meta",
            "title",
            "body",
            "div",
            "style",
        }
        assert not re.search(r"(?i)\b(?:src|href)\s*=", markup)
        assert not re.search(r"(?i)url\(\s*[\"']?\s*(?:https?:)?//|@import", html), name
        remote = (
            r"(?i)(?:src|href)\s*=\s*[\"'`]\s*(?:https?:|wss?:)?//"
            r"|(?:import|importScripts|fetch)\(\s*[\"'`]\s*(?:https?|wss?):"
        )
        assert not re.search(remote, html), name
        assert re.findall(r"fetch\(([^)]{0,30})", html)
        for call in re.findall(r"fetch\(([^)]{0,30})", html):
            assert call.startswith('"data:') or not call.startswith(('"', "'", "`")), call
        assert not list(info.path.parent.glob(".*.tmp")), "a temporary file is left behind"


def test_scene_has_robot_belt_part_line_and_settling_marker(pages, plans):
    for name, info in pages.items():
        paths = objects(info.path.read_text(encoding="utf-8"))
        robot = {p for p in paths if p.startswith("/meshcat/robot/")}
        for expected in ("belt", "part", "line", "settle", "floor"):
            assert f"/meshcat/{expected}" in paths, (name, expected)
        visuals = placements_at(plans[name].scenario.robot, plans[name].trajectory.q[0])
        # Every visual is shown: one object per primitive, one per material of a mesh.
        assert {p.rsplit("/", 1)[0] for p in robot} == set(visuals), name
    ur5 = objects(pages["ur5_tool_down"].path.read_text(encoding="utf-8"))
    assert len([p for p in ur5 if p.startswith("/meshcat/robot/")]) > 7  # sub-meshes


def test_animation_runs_in_real_time_from_t0_to_tf(pages, plans):
    for name, info in pages.items():
        plan = plans[name]
        tracks = animation(info.path.read_text(encoding="utf-8"))
        frames = info.frames
        assert (frames - 2) / FPS < plan.tf <= (frames - 1) / FPS + 1e-9
        assert info.duration == pytest.approx((frames - 1) / FPS)
        for path, track in tracks.items():
            for values in track.values():
                np.testing.assert_array_equal(values[:, 0], np.arange(frames), err_msg=path)
        # The part rides the belt at the belt's speed.
        part = tracks["/meshcat/part"][".position"]
        np.testing.assert_allclose(
            part[:, 1:], plan.scenario.part_position(np.arange(frames) / FPS), atol=1e-6
        )
        # The robot starts and ends where the plan does.
        for k, q in ((0, plan.trajectory.q[0]), (frames - 1, plan.trajectory.q[-1])):
            for path, position in placements_at(plan.scenario.robot, q).items():
                np.testing.assert_allclose(tracks[path][".position"][k, 1:], position, atol=1e-5)


def test_replays_a_simulation_s_own_motion(plans, tmp_path):
    plan = plans["paper_case1"]
    t = np.linspace(0.0, 1.0, 11)
    held = np.repeat(plan.trajectory.q[:1], len(t), axis=0)  # the arm never moves
    simulation = types.SimpleNamespace(plan=plan, t=t, q=held)
    info = replay(simulation, tmp_path / "sim.html")
    assert info.frames == 31
    tracks = animation(info.path.read_text(encoding="utf-8"))
    for path, position in placements_at(plan.scenario.robot, held[0]).items():
        np.testing.assert_allclose(tracks[path][".position"][:, 1:] - position, 0.0, atol=1e-6)


def test_replays_a_real_simulation_with_its_own_settling_point(plans, tmp_path):
    from dpct.simulation.run import simulate

    simulation = simulate(plans["paper_case1"])
    html = replay(simulation, tmp_path / "sim.html").path.read_text(encoding="utf-8")
    (marker,) = [
        c for c in commands(html) if c["type"] == "set_transform" and c["path"] == "/meshcat/settle"
    ]
    expected = [np.interp(simulation.settling_time, simulation.t, x) for x in simulation.hand.T]
    np.testing.assert_allclose(np.array(marker["matrix"])[12:15], expected, atol=1e-9)
    last = animation(html)["/meshcat/robot/hand_0"][".position"][-1, 1:]
    np.testing.assert_allclose(
        last,
        placements_at(simulation.plan.scenario.robot, simulation.q[-1])["/meshcat/robot/hand_0"],
        atol=1e-5,
    )


def test_time_objective_has_no_belt_and_no_part(plans, tmp_path):
    scenario = plans["paper_case1"].scenario
    plan = dpct.plan(scenario.replace(objective="time", belt_velocity=None, part_start=None))
    html = replay(plan, tmp_path / "time.html").path.read_text(encoding="utf-8")
    paths = objects(html)
    assert "/meshcat/line" in paths
    assert "/meshcat/belt" not in paths and "/meshcat/part" not in paths


# ------------------------------------------------------------------ tidy export


def test_the_export_starts_no_process_and_opens_no_socket(plans, tmp_path, monkeypatch):
    spy = NetworkSpy(monkeypatch)
    info = replay(plans["ur5_tool_down"], tmp_path / "ok.html")
    assert not spy.calls
    assert info.size > 1e6 and VIEWER_LINE in info.path.read_text()


def test_a_failed_export_writes_nothing(plans, tmp_path, monkeypatch):
    import meshcat

    target = tmp_path / "previous.html"
    target.write_text("previous")

    def broken(self):
        raise RuntimeError("boom")

    monkeypatch.setattr(meshcat.Visualizer, "static_html", broken)
    with pytest.raises(RuntimeError, match="boom"):
        replay(plans["paper_case1"], target)
    assert target.read_text() == "previous"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["previous.html"]


def test_a_command_meshcat_refuses_is_an_error(plans, tmp_path, monkeypatch):
    from meshcat.servers.zmqserver import ZMQWebSocketBridge

    def refuse(self, frames):
        self.zmq_socket.send(b"error: expected 3 frames")

    monkeypatch.setattr(ZMQWebSocketBridge, "handle_zmq", refuse)
    with pytest.raises(RuntimeError, match=r"refused the set_object command at /meshcat/robot/"):
        replay(plans["paper_case1"], tmp_path / "page.html")
    assert not list(tmp_path.iterdir())


def test_bad_inputs_fail_before_any_work(plans, tmp_path, monkeypatch):
    import dpct.output.replay as module

    def export(*args, **kwargs):
        pytest.fail("the export started")

    monkeypatch.setattr(module, "_export", export)
    monkeypatch.setattr(module, "_import_meshcat", export)
    plan = plans["paper_case1"]
    with pytest.raises(dpct.InvalidInput, match="directory"):
        replay(plan, tmp_path)
    with pytest.raises(dpct.InvalidInput, match="does not exist"):
        replay(plan, tmp_path / "missing" / "page.html")
    with pytest.raises(dpct.InvalidInput, match="cannot replay a str"):
        replay("plan.json", tmp_path / "page.html")
    bad = types.SimpleNamespace(plan=plan, t=np.arange(3.0), q=np.zeros((3, 5)))
    with pytest.raises(dpct.InvalidInput, match=r"q of shape \(K, 2\)"):
        replay(bad, tmp_path / "page.html")
    for fps in (0, True):  # a bool is not a frame rate
        with pytest.raises(dpct.InvalidInput, match="fps"):
            replay(plan, tmp_path / "page.html", fps=fps)
    assert not list(tmp_path.iterdir())


# ------------------------------------------------------------------ the browser


def chromium() -> str:
    found = shutil.which("chromium") or shutil.which("chromium-browser")
    if found is None:
        pytest.fail(
            "chromium is not installed, and the replay must be checked in a real browser: "
            "install Debian's chromium (`apt-get install chromium`; .ci/run does)"
        )
    return found


def tiles_script(total: int, states: list[dict]) -> str:
    """JavaScript run right after the viewer is made.

    Once the page's ``total`` commands have run, it pauses the animation and, for each
    state, seeks to its time t [s], hides its paths under /meshcat, renders, and copies the
    WebGL canvas into one tile of a canvas laid over the page; then it paints the marker
    into that canvas and writes it, as a PNG data URL, into ``<pre id="dpct-tiles">``.
    """

    def path(p: str) -> list[str]:
        return ["meshcat", *p.split("/")] if p else ["meshcat"]

    spec = json.dumps(
        [{"t": float(s["t"]), "hide": [path(p) for p in s.get("hide", ())]} for s in states]
    )
    return f"""
(function () {{
  var total = {total}, states = {spec}, W = {TILE[0]}, H = {TILE[1]}, COLS = {COLS};
  var handled = 0, handle = viewer.handle_command_bytearray.bind(viewer);
  viewer.handle_command_bytearray = function (b) {{ handle(b); handled += 1; }};
  function ready() {{
    if (handled < total || viewer.animator.actions.length === 0) {{
      setTimeout(ready, 20);
      return;
    }}
    viewer.animator.pause();
    viewer.set_3d_pane_size(W, H);
    var out = document.createElement("canvas");
    out.width = COLS * W;
    out.height = Math.ceil(states.length / COLS) * H;
    var ctx = out.getContext("2d");
    ctx.fillStyle = "#000000";
    ctx.fillRect(0, 0, out.width, out.height);
    states.forEach(function (state, i) {{
      var hidden = state.hide.map(function (p) {{ return viewer.scene_tree.find(p).object; }});
      hidden.forEach(function (o) {{ o.visible = false; }});
      viewer.animator.seek(state.t);
      viewer.render();
      ctx.drawImage(viewer.renderer.domElement, (i % COLS) * W, Math.floor(i / COLS) * H);
      hidden.forEach(function (o) {{ o.visible = true; }});
    }});
    ctx.fillStyle = "#ff00ff";
    ctx.fillRect(0, 0, 8, 8);
    out.style.cssText = "position:fixed;left:0;top:0;z-index:9998";
    document.body.appendChild(out);
    var png = document.createElement("pre");
    png.id = "dpct-tiles";
    png.textContent = out.toDataURL("image/png");
    document.body.appendChild(png);
  }}
  window.addEventListener("load", ready);
}})();
"""


def run_chromium(page: Path, out: Path, *args: str) -> bytes:
    """Headless chromium on ``page`` with ``args`` and a fresh profile; what it printed.

    Its output goes to files next to ``out`` (not to pipes that a child left behind could
    hold open). If it does not end within CHROMIUM_TIMEOUT, it and every process it started
    (its own session and process group) are killed, and the test fails with the command to
    rerun by hand.
    """
    profile = out.with_suffix(".profile")
    cmd = [chromium(), *CHROMIUM_FLAGS, f"--user-data-dir={profile}", *args, page.as_uri()]
    stdout, stderr = out.with_suffix(".stdout"), out.with_suffix(".stderr")
    with stdout.open("wb") as o, stderr.open("wb") as e:
        proc = subprocess.Popen(
            cmd, stdin=subprocess.DEVNULL, stdout=o, stderr=e, start_new_session=True
        )
        timed_out = False
        try:
            proc.wait(timeout=CHROMIUM_TIMEOUT)
        except subprocess.TimeoutExpired:
            timed_out = True
        finally:
            if proc.returncode is None:  # timed out, or this test was interrupted
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
    if timed_out:
        size = page.stat().st_size / 1e6
        pytest.fail(
            f"chromium did not finish {page} ({size:.1f} MB) within {CHROMIUM_TIMEOUT} s and "
            f"was killed with all its processes (a run takes 3-15 s on 2 cores; on one that "
            f"idles instead, see this module's docstring). "
            f"Its stderr is in {stderr}. Rerun it by hand (add --enable-logging=stderr --v=1 "
            f"to see more; rm -rf the profile for a cold start):\n  {shlex.join(cmd)}",
            pytrace=False,
        )
    if proc.returncode != 0:
        pytest.fail(
            f"chromium exited with {proc.returncode} on {page}; rerun it by hand:\n"
            f"  {shlex.join(cmd)}\nThe end of its stderr:\n"
            + stderr.read_bytes().decode(errors="replace")[-2000:],
            pytrace=False,
        )
    return stdout.read_bytes()


def rgb(png: Path) -> np.ndarray:
    """The pixels of a PNG, as RGB integers."""
    from PIL import Image  # a dependency of meshcat, which imports it

    with Image.open(png) as image:
        return np.asarray(image.convert("RGB"), dtype=int)


def screenshot(page: Path, out: Path, netlog: Path) -> np.ndarray:
    """A TILE-sized screenshot of ``page`` itself, untouched, with its network log."""
    run_chromium(
        page,
        out,
        f"--window-size={TILE[0]},{TILE[1]}",
        f"--virtual-time-budget={BUDGET['as_exported']}",
        f"--screenshot={out}",
        f"--log-net-log={netlog}",
    )
    assert out.is_file(), f"chromium wrote no screenshot of {page}"
    pixels = rgb(out)
    assert pixels.shape == (TILE[1], TILE[0], 3)
    return pixels


def shots(page: Path, out: Path, states: dict[str, dict]) -> dict[str, np.ndarray]:
    """Renders of the page in several states (name -> t and hide), all in one browser."""
    html = page.read_text(encoding="utf-8")
    assert html.count(VIEWER_LINE) == 1
    script = tiles_script(html.count('fetch("data:'), list(states.values()))
    copy = out.with_suffix(".html")
    copy.write_text(html.replace(VIEWER_LINE, VIEWER_LINE + script), encoding="utf-8")
    dom = run_chromium(
        copy,
        out,
        f"--window-size={TILE[0]},{TILE[1]}",
        f"--virtual-time-budget={BUDGET['tiles']}",
        "--dump-dom",
    )
    found = re.search(rb'<pre id="dpct-tiles">data:image/png;base64,([A-Za-z0-9+/=]+)<', dom)
    assert found, f"{page.name} did not finish loading in chromium"
    out.write_bytes(base64.b64decode(found.group(1)))
    pixels = rgb(out)
    rows = -(-len(states) // COLS)
    assert pixels.shape == (rows * TILE[1], COLS * TILE[0], 3)
    assert tuple(pixels[2, 2]) == MARKER, f"{page.name}: the tiles have no marker"
    w, h = TILE
    renders = {}
    for i, name in enumerate(states):
        tile = pixels[(i // COLS) * h : (i // COLS + 1) * h, (i % COLS) * w : (i % COLS + 1) * w]
        tile[:8, :8] = tile[8, 8]  # the marker's corner, painted out in every render alike
        renders[name] = tile
    return renders


def changed(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Mask of the pixels that differ between two renders."""
    return np.abs(a - b).max(axis=2) > CHANGED


def page_requests(netlog: Path) -> list[str]:
    """URLs that the page itself (not the browser's own services) asked the network for."""
    log = json.loads(netlog.read_text())
    start = log["constants"]["logEventTypes"]["URL_REQUEST_START_JOB"]
    return [
        event["params"]["url"]
        for event in log["events"]
        if event["type"] == start
        and event.get("params", {}).get("url")
        and event["params"].get("initiator") != "not an origin"
    ]


def assert_framed(cell: np.ndarray, empty: np.ndarray, name: str) -> None:
    """The workcell fills the view and is not cut off by its edges."""
    rows, cols = np.nonzero(changed(cell, empty))
    h, w = cell.shape[:2]
    assert max((rows.max() - rows.min()) / h, (cols.max() - cols.min()) / w) > 0.6, name
    assert rows.min() > 0 and cols.min() > 0, name
    assert rows.max() < h - 1 and cols.max() < w - 1, name


def browser_views(page: Path, out: Path, states: dict[str, dict]):
    """The renders of ``states`` (see :func:`shots`), and the page as exported, untouched
    and playing, with the network log of that run; the two browsers run side by side."""
    exported = out.with_name(out.stem + "_as_exported.png")
    netlog = exported.with_suffix(".netlog.json")
    with ThreadPoolExecutor(max_workers=2) as pool:
        renders = pool.submit(shots, page, out, states)
        as_exported = pool.submit(screenshot, page, exported, netlog)
        return renders.result(), as_exported.result(), page_requests(netlog)


def assert_drawn(s: dict, as_exported, requests: list, name: str) -> None:
    """The robot, belt and part are drawn, framed, and the exported page stands alone.

    Drawn: the scene is not the empty meshcat scene, and each of the robot, the belt and the
    part covers pixels of its own. The page as exported draws the scene on its own, and asks
    the network for nothing.
    """
    size = TILE[0] * TILE[1]
    assert changed(s["t0"], s["empty"]).sum() > 0.08 * size
    assert changed(s["t0"], s["no_robot"]).sum() > 0.015 * size
    assert changed(s["t0"], s["no_belt"]).sum() > 0.012 * size
    assert changed(s["t0"], s["no_part"]).sum() > 250
    assert_framed(s["no_floor"], s["empty"], name)
    assert changed(as_exported, s["empty"]).sum() > 0.08 * size
    assert requests == []


def session_members(sid: int) -> list[int]:
    """Live processes (not zombies waiting to be reaped) in session ``sid``."""
    found = []
    for entry in Path("/proc").iterdir():
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except (OSError, NotADirectoryError):
            continue
        if entry.name.isdigit() and fields[0] != "Z" and int(fields[3]) == sid:
            found.append(int(entry.name))
    return found


def test_a_chromium_that_hangs_is_killed_and_the_failure_says_how_to_rerun_it(
    tmp_path, monkeypatch
):
    page = tmp_path / "spin.html"
    page.write_text("<!DOCTYPE html><script>while (true) {}</script>", encoding="utf-8")
    started = []
    popen = subprocess.Popen

    def spy(*args, **kwargs):
        started.append(popen(*args, **kwargs))
        return started[-1]

    killed = []
    killpg = os.killpg

    def kill_spy(pgid, sig):
        killed.append((pgid, sig))
        killpg(pgid, sig)

    monkeypatch.setattr(subprocess, "Popen", spy)
    monkeypatch.setattr(os, "killpg", kill_spy)
    monkeypatch.setattr(sys.modules[__name__], "CHROMIUM_TIMEOUT", 3)
    with pytest.raises(pytest.fail.Exception) as failure:
        run_chromium(page, tmp_path / "spin.png", "--dump-dom")
    message = str(failure.value)
    assert f"did not finish {page} (0.0 MB) within 3 s" in message
    assert shlex.split(message.rsplit("\n", 1)[1]) == started[0].args
    assert started[0].returncode == -signal.SIGKILL
    # The whole process group, not the browser alone (its children would linger a moment).
    assert killed == [(started[0].pid, signal.SIGKILL)]
    for _ in range(50):  # SIGKILL is delivered at once, but a process can take a moment to die
        if not session_members(started[0].pid):
            break
        time.sleep(0.1)
    assert not session_members(started[0].pid), "a chromium process is left behind"


def test_browser_draws_and_moves_planar2(pages, plans, tmp_path):
    info, plan = pages["paper_case1"], plans["paper_case1"]
    s, as_exported, requests = browser_views(
        info.path,
        tmp_path / "planar2.png",
        {
            "t0": {"t": 0.0},
            "tf": {"t": plan.tf},
            "empty": {"t": 0.0, "hide": ("",)},
            "t0_again": {"t": 0.0},
            "no_robot": {"t": 0.0, "hide": ("robot",)},
            "no_belt": {"t": 0.0, "hide": ("belt",)},
            "no_part": {"t": 0.0, "hide": ("part",)},
            "no_floor": {"t": 0.0, "hide": ("floor",)},
        },
    )
    size = TILE[0] * TILE[1]
    # Drawn: about 16 %, 4 %, 3.5 % and 800 pixels here.
    assert_drawn(s, as_exported, requests, "planar2")
    # Moving: t0 and tf differ (about 7 % here) far beyond two renders of t0 (0 here).
    noise = changed(s["t0"], s["t0_again"]).sum()
    motion = changed(s["t0"], s["tf"]).sum()
    assert motion > max(0.02 * size, 10 * noise), (motion, noise)


def test_browser_draws_and_moves_ur5(pages, plans, tmp_path):
    info, plan = pages["ur5_tool_down"], plans["ur5_tool_down"]
    s, as_exported, requests = browser_views(
        info.path,
        tmp_path / "ur5.png",
        {
            "t0": {"t": 0.0},
            "tf": {"t": plan.tf},
            "empty": {"t": 0.0, "hide": ("",)},
            "no_robot": {"t": 0.0, "hide": ("robot",)},
            "no_belt": {"t": 0.0, "hide": ("belt",)},
            "no_part": {"t": 0.0, "hide": ("part",)},
            "no_floor": {"t": 0.0, "hide": ("floor",)},
        },
    )
    assert_drawn(s, as_exported, requests, "ur5")
    assert changed(s["t0"], s["tf"]).sum() > 0.02 * TILE[0] * TILE[1]
