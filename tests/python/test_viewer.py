"""The viewer's server side: a page's settings checked by the scene schema (the same
errors as `--set` and files), no file paths from the page, the work cap, rock conoscopy
of the grain under the crosshair, and the server fuzzed over its WebSocket with malformed
and hostile messages, floods, many pages and pages that leave mid-render."""

from __future__ import annotations

import json
import struct
import time
import tomllib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from urllib.request import urlopen

import pytest
import tomli_w
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from thinsection.apps.viewer.views import MAX_VIEW_WORK, ROCK_PRESETS, Viewer, ViewError, work
from thinsection.render import effective_scene
from thinsection.rocks import grains
from thinsection.scene import Scene, SceneError, parse_setting
from viewer_support import ROOT, http_url, viewer_server, ws_url

QUARTZ = ROOT / "examples" / "quartz-thin-section.toml"
GRANITE = ROOT / "examples" / "granite.toml"


@pytest.mark.parametrize("name", [n for n in ROCK_PRESETS if (ROOT / "examples" / f"{n}.toml").exists()])
def test_presets_are_the_example_rocks(name: str) -> None:
    doc = tomllib.loads((ROOT / "examples" / f"{name}.toml").read_text())
    assert ROCK_PRESETS[name]["rock"] == doc["rock"]
    assert ROCK_PRESETS[name]["field_of_view_um"] == doc["film"]["field_of_view_um"]
    assert ROCK_PRESETS[name]["title"] == doc["title"]


@pytest.mark.parametrize("name", list(ROCK_PRESETS))
def test_every_preset_of_the_menu_is_a_viewable_rock(name: str) -> None:
    """The specimen menu lists every preset of the registry (the library of rocks), and each
    entry, sent as the page sends it, reads as a scene of that rock within the work cap."""
    from thinsection.rocks import PRESETS

    assert list(ROCK_PRESETS) == list(PRESETS)
    entry = ROCK_PRESETS[name]
    # as the page's menu sends it (static/viewer.js): the rock, no specimen, the preset's field
    settings = {"rock": entry["rock"], "specimen": None, "film.field_of_view_um": entry["field_of_view_um"]}
    s = Viewer(QUARTZ).scene(settings)
    assert s["rock"]["preset"] == name
    assert work(s) <= MAX_VIEW_WORK, (name, work(s))


def test_settings_go_through_the_scene_schema() -> None:
    v = Viewer(QUARTZ)
    s = v.scene(
        {"microscope.stage_deg": 30, "microscope.analyzer_deg": False, "plate": [{"accessory": "quarter_wave"}]}
    )
    assert s["microscope"]["stage_deg"] == 30.0 and s["microscope"]["analyzer_deg"] is False
    assert s["film"]["width"] == 512 and s["plate"][0]["accessory"] == "quarter_wave"
    assert v.scene({"microscope.mode": "conoscopic"})["film"]["width"] == 256
    # a bad value: the error the file (and --set) gives, without the file's name
    with pytest.raises(SceneError) as by_set:
        Scene.load(QUARTZ, [parse_setting("microscope.stage_deg=abc")])
    with pytest.raises(ViewError) as by_page:
        v.scene({"microscope.stage_deg": "abc"})
    assert str(by_page.value) == str(by_set.value).removeprefix(f"{QUARTZ}: ")


@pytest.mark.parametrize(
    "settings, size, match",
    [
        ({"illuminant.file": "/etc/passwd"}, None, "cannot name files"),
        ({"illuminant": {"file": "../../secret.csv"}}, None, "cannot name files"),
        ({"rock.labels": "/etc/shadow", "rock.table": "x.csv"}, None, "cannot name files"),
        ({"rock": {"ebsd": "/dev/zero"}}, None, "cannot name files"),
        ({"film.width": 100000}, None, "film size"),
        ({"render.threads": 1000}, None, "threads"),
        ({"wavelengths.samples": 4096}, None, "at most"),
        ({"plate": [{"accessory": "quarter_wave"}] * 3}, None, "at most 2 accessory plates"),
        ({"microscope.stage_deg": 1e400}, None, "stage_deg"),  # inf from JSON
        ({"microscope.stage_deg": [1, 2]}, None, "stage_deg"),
        ({"microscope.na": {"a": 1}}, None, "na"),
        ({"specimen.mineral": "x" * 90}, None, "mineral"),
        ({"": 1}, None, "key path"),
        ({f"k{i}": 1 for i in range(100)}, None, "at most"),
        ({"microscope.stage_deg": 0}, 100000, "size"),
        ({"microscope.stage_deg": 0}, "512", "size"),
        ({"microscope.stage_deg": 0}, True, "size"),
        ([1, 2], None, "object"),
        ("microscope.stage_deg=3", None, "object"),
    ],
)
def test_refused_settings(settings, size, match: str) -> None:
    with pytest.raises(ViewError, match=match):
        Viewer(QUARTZ).scene(settings, size)


def test_work_cap_is_the_work_of_the_render() -> None:
    s = Viewer(QUARTZ).scene({"render.supersample": 2}, 128)
    assert work(s) == 128 * 128 * 4 * 81 <= MAX_VIEW_WORK


def test_rock_conoscopy_is_the_grain_under_the_crosshair() -> None:
    """The crosshair marks the stage's axis: the same grain at every stage angle (the map's
    centre pixel at stage 0), a single crystal that the stage turns, rendered quick."""
    v = Viewer(GRANITE)
    ortho = Scene.load(GRANITE, [("film.width", 128), ("film.height", 128)])
    g = grains(ortho)
    gid = int(g.ids[64, 64])
    entry = next(e for e in g.table if e["id"] == gid)
    for stage in (0.0, 30.0, 77.0):
        s = v.scene({"microscope.mode": "conoscopic", "microscope.stage_deg": stage}, 128)
        assert s.conoscopic and "rock" not in s and s["microscope"]["stage_deg"] == stage
        assert s["specimen"]["mineral"] == entry["mineral"]
        assert s["specimen"]["euler_deg"] == pytest.approx(entry["euler_deg"])
        assert s["specimen"]["thickness_um"] == ortho["rock"]["thickness_um"]
        assert (s["render"]["method"], s["render"]["supersample"]) == ("analytic", 1)
        assert s["wavelengths"] == ortho["wavelengths"]
    key = v.stage_key({"microscope.mode": "conoscopic", "microscope.stage_deg": 0}, 128)
    assert key is not None and key == v.stage_key({"microscope.mode": "conoscopic", "microscope.stage_deg": 45}, 128)


def test_the_grain_figure_is_close_to_the_reference() -> None:
    """One point per pixel is enough for one crystal's figure: mean ΔE00 < 1 against 4 × 4
    points (the convergence of bench/viewer.py), at a fraction of the work."""
    from thinsection import render
    from thinsection.colour import delta_e00_srgb

    s = Viewer(GRANITE).scene({"microscope.mode": "conoscopic"}, 128)
    ref = s.replace(supersample=4)
    a, b = render(s, spectral=False, progress=False), render(ref, spectral=False, progress=False)
    assert float(delta_e00_srgb(a.srgb, b.srgb)[s.lit_mask].mean()) < 1.0
    assert work(s) * 16 == work(ref)


@pytest.mark.parametrize("example", ["granite.toml", "marble.toml"])
def test_the_plate_on_a_rock_at_the_default_film_is_degraded_not_refused(example: str) -> None:
    """The README's example: the red plate on the granite at 512² was 5.78e8 evaluations,
    over the cap; the view gives up supersampling (4 × 4 -> 3 × 3 points) and says so."""
    v = Viewer(ROOT / "examples" / example)
    plate = {"plate": [{"accessory": "first_order_red"}]}
    asked = Scene.load(ROOT / "examples" / example, [("film.width", 512), ("film.height", 512)]).replace(
        plate=plate["plate"]
    )
    assert work(asked) > MAX_VIEW_WORK and asked["render"]["supersample"] == 4
    s, note = v.view(plate)
    assert s["film"]["width"] == 512 and work(s) <= MAX_VIEW_WORK
    assert s["render"]["supersample"] == 3 and work(s.replace(supersample=4)) > MAX_VIEW_WORK
    assert note == "degraded: supersample 3 instead of 4 (budget)"
    assert v.view({})[1] is None  # within the cap: nothing given up
    levels = v.levels(s)
    assert levels[-1]()["render"]["supersample"] == 3  # what Save writes and render --from re-renders


@pytest.mark.parametrize(
    "settings, what, note",
    [
        ({"render.supersample": 64}, ("render", "supersample"), "supersample 5 instead of 64"),
        ({"render.method": "coherent", "render.rays_per_pixel": 2**24}, ("render", "rays_per_pixel"), "rays per pixel"),
        ({"render.method": "coherent", "render.rays": 2**40}, ("render", "rays"), "rays instead of"),
        ({"render.method": "map", "render.rays_per_pixel": 2**24}, ("render", "rays_per_pixel"), "rays per pixel"),
    ],
)
def test_a_view_over_the_cap_gives_up_the_least(settings, what, note: str) -> None:
    s, got = Viewer(QUARTZ).view(settings)
    assert work(s) <= MAX_VIEW_WORK and note in got and got.startswith("degraded: ")
    # the largest that fits: one more point or 20 % more rays would not
    v = s[what[0]][what[1]]
    more = v + 1 if what[1] == "supersample" else int(v * 1.2) + 1
    assert work(s.replace(render={what[1]: more})) > MAX_VIEW_WORK


def test_a_view_whose_quick_level_is_over_the_cap_is_refused(monkeypatch) -> None:
    from thinsection.apps.viewer import views

    v = Viewer(QUARTZ)
    quick = v.scene({}).replace(supersample=1, wavelengths=(380, 780, 16))
    monkeypatch.setattr(views, "MAX_VIEW_WORK", work(quick) - 1)
    with pytest.raises(ViewError, match="even at the quickest settings"):
        v.view({})
    monkeypatch.setattr(views, "MAX_VIEW_WORK", work(quick))
    s, note = v.view({})
    assert work(s) == work(quick) and note == "degraded: 16 wavelengths instead of 81 (budget)"


def test_levels_end_with_the_scene_itself() -> None:
    v = Viewer(QUARTZ)
    s = v.scene({}, 256)
    levels = [make() for make in v.levels(s)]
    assert levels[0]["film"]["width"] == 64 and levels[0]["wavelengths"]["samples"] == 16
    assert levels[-1].to_toml() == effective_scene(s).to_toml()


def test_a_rock_keeps_its_map_at_the_coarse_level(tmp_path: Path) -> None:
    """A generated rock without rock.pixel_um (its map pixel: the film's) keeps the full
    film's map on the coarse film: 8 µm twin lamellae span two pixels of the 512² map
    over 2 mm but would not of the 128² one, which the core refuses."""
    from thinsection import render

    doc = tomllib.loads((ROOT / "bench" / "scenes" / "granite_1024.toml").read_text())
    doc["rock"].pop("pixel_um", None)
    doc["film"].update(width=512, height=512)
    path = tmp_path / "granite.toml"
    path.write_text(tomli_w.dumps(doc))
    v = Viewer(path)
    s = v.scene({}, 512)
    coarse = v.levels(s)[0]()
    assert coarse["film"]["width"] == 128
    assert coarse["rock"]["pixel_um"] == pytest.approx(2000 / 512)
    img = render(coarse, spectral=False, progress=False)
    assert img.srgb.shape[:2] == (128, 128)


# --- the server over its WebSocket ---


def _recv(ws, timeout: float = 30.0):
    m = ws.recv(timeout=timeout)
    if isinstance(m, bytes):
        n = struct.unpack("<I", m[:4])[0]
        head = json.loads(m[4 : 4 + n])
        assert len(m) - 4 - n == head["width"] * head["height"] * 3
        return head
    return json.loads(m)


def _until(ws, pred, timeout: float = 60.0):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        m = _recv(ws, timeout)
        if pred(m):
            return m
    raise AssertionError("no such message")


def _ping(ws, i: int = 999) -> None:
    ws.send(json.dumps({"type": "ping", "id": i}))
    _until(ws, lambda m: m.get("type") == "pong" and m.get("id") == i, 30)


HOSTILE = [
    "not json",
    "[]",
    "3",
    "null",
    '"view"',
    "{}",
    '{"type": 5}',
    '{"type": "rm -rf /"}',
    '{"type": "view", "id": "x"}',
    '{"type": "view", "id": true}',
    '{"type": "view", "id": 1, "settings": 7}',
    '{"type": "view", "id": 1, "settings": {"illuminant.file": "/etc/passwd"}}',
    '{"type": "view", "id": 1, "settings": {"illuminant": {"file": "/proc/self/environ"}}}',
    '{"type": "view", "id": 1, "settings": {"rock.ebsd": "../../../../etc/hosts"}}',
    '{"type": "view", "id": 1, "settings": {"microscope.stage_deg": 1e999}}',
    '{"type": "view", "id": 1, "settings": {"microscope.stage_deg": NaN}}',
    '{"type": "view", "id": 1, "settings": {"film.width": 99999999}}',
    '{"type": "view", "id": 1, "settings": {"specimen.thickness_um": -5}}',
    '{"type": "view", "id": 1, "settings": {"specimen.mineral": "\\u0000\\n"}}',
    '{"type": "view", "id": 1, "settings": {"plate": [' + ",".join(['{"accessory": "quarter_wave"}'] * 200) + "]}}",
    '{"type": "view", "id": 1, "size": -1}',
    '{"type": "view", "id": 1, "settings": {"a.b.c.d.e.f.g": 1}}',
    '{"type": "view", "id": 1, "settings": {"microscope": 5}}',
    '{"type": "view", "id": 12345678901234567890123, "settings": {"plate.99.accessory": "x"}}',
    "[" * 30000 + "]" * 30000,
    '{"type": "view", "id": 1, "settings": {"microscope.stage_deg": 1' + "0" * 4300 + "}}",  # Python reads no more
    '{"type": "view", "id": 1' + "0" * 5000 + "}",
    '{"type": "view", "id": 1, "settings": {"plate": ' + "[" * 5000 + "]" * 5000 + "}}",
    '{"type": "view", "id": 1, "settings": {"plate": ' + "[" * 40 + "]" * 40 + "}}",  # parsed, but too deep
    '{"type": "view", "id": 9007199254740993}',  # not a JavaScript number
]


def test_fuzzed_server_answers_and_keeps_serving(tmp_path: Path) -> None:
    with viewer_server(QUARTZ, tmp_path) as (url, proc):
        with connect(ws_url(url)) as ws:
            assert _recv(ws)["type"] == "hello"
            for text in HOSTILE:
                ws.send(text)
                reply = _until(ws, lambda m: m.get("type") in ("error", "frame"), 30)
                assert reply["type"] == "error" and reply["message"] and "\n" not in reply["message"], text[:80]
            ws.send(b"\x00\x01binary")
            assert _until(ws, lambda m: m.get("type") == "error")["message"].startswith("message: must be JSON text")
            _ping(ws)
            # a flood of views: the newest wins, the server still answers
            for i in range(1, 401):
                ws.send(
                    json.dumps({"type": "view", "id": i, "size": 128, "settings": {"microscope.stage_deg": i % 90}})
                )
            last = _until(ws, lambda m: m.get("type") == "frame" and m["id"] == 400 and m["final"], 120)
            assert last["width"] == 128
            _ping(ws, 1000)
            # saves and the TOML of the newest view
            ws.send('{"type": "toml", "id": 5}')
            toml = _until(ws, lambda m: m.get("type") == "toml")
            assert "stage_deg = 40" in toml["text"]  # 400 % 90
        # a message over the size limit closes that page only
        with connect(ws_url(url)) as ws:
            _recv(ws)
            ws.send(json.dumps({"type": "view", "settings": {"title": "x" * 100_000}}))
            with pytest.raises(ConnectionClosed):
                for _ in range(5):
                    _recv(ws, 10)
        with connect(ws_url(url)) as ws:
            _recv(ws)
            _ping(ws)
        assert proc.poll() is None
        proc.terminate()
        assert "Traceback" not in proc.communicate(timeout=10)[1]


def test_many_pages_and_pages_that_leave_mid_render(tmp_path: Path) -> None:
    with viewer_server(QUARTZ, tmp_path) as (url, proc):

        def health():
            with urlopen(http_url(url, "healthz"), timeout=10) as r:
                return json.loads(r.read())

        threads_before = health()["threads"]
        for i in range(6):  # leave while a 512² render (seconds) is running
            with connect(ws_url(url)) as ws:
                _recv(ws)
                ws.send(json.dumps({"type": "view", "id": 1, "settings": {"microscope.stage_deg": i}}))
                _until(ws, lambda m: m.get("type") == "frame")

        def one_page(i: int) -> dict:
            with connect(ws_url(url)) as ws:
                _recv(ws)
                ws.send(
                    json.dumps({"type": "view", "id": 7, "size": 128, "settings": {"microscope.stage_deg": 10 * i}})
                )
                return _until(ws, lambda m: m.get("type") == "frame" and m["final"], 120)

        with ThreadPoolExecutor(5) as ex:
            finals = list(ex.map(one_page, range(5)))
        assert all(f["width"] == 128 and f["id"] == 7 for f in finals)
        time.sleep(1.0)
        h = health()
        assert h["clients"] == 0 and h["threads"] <= threads_before + 40  # asyncio's bounded thread pool
        assert proc.poll() is None


def test_stage_turns_from_the_basis_are_checked_and_refined(tmp_path: Path) -> None:
    with viewer_server(QUARTZ, tmp_path) as (url, proc):
        with connect(ws_url(url)) as ws:
            _recv(ws)
            ws.send(json.dumps({"type": "view", "id": 1, "size": 128, "settings": {"microscope.stage_deg": 0}}))
            _until(ws, lambda m: m.get("type") == "frame" and m["final"])
            _until(ws, lambda m: m.get("type") == "stage_ready")
            for i, bad in enumerate(("abc", 1e999, [1], None)):  # the schema checks the stage alone
                ws.send(
                    json.dumps({"type": "view", "id": 10 + i, "size": 128, "settings": {"microscope.stage_deg": bad}})
                )
                m = _until(ws, lambda m: m.get("type") in ("error", "frame"))
                if bad is None:  # absent: the scene's own stage angle
                    assert m["type"] == "frame" and m["turn_deg"] == 0.0
                else:
                    assert m["type"] == "error" and "stage_deg" in m["message"]
            ws.send(json.dumps({"type": "view", "id": 20, "size": 128, "settings": {"microscope.stage_deg": 30}}))
            m = _until(ws, lambda m: m.get("type") == "frame" and m["id"] == 20)
            assert m["method"] == "stage basis" and m["turn_deg"] == 30.0 and m["width"] == 128
            m = _until(ws, lambda m: m.get("type") == "frame" and m["id"] == 20 and m["final"])
            assert m["method"] == "analytic"
        assert proc.poll() is None


def test_view_command_line(tmp_path: Path, capsys) -> None:
    from thinsection.apps import cli

    assert cli.main(["view", "--no-browser", "--port", "70000"]) == 1
    assert "--port 70000" in capsys.readouterr().err
    assert cli.main(["view", "--no-browser", "--save-dir", str(tmp_path / "nope")]) == 1
    assert "--save-dir" in capsys.readouterr().err
    assert cli.main(["view", str(tmp_path / "missing.toml"), "--no-browser", "--port", "0"]) == 1
    err = capsys.readouterr().err
    assert "missing.toml" in err and err.count("\n") == 1
    # another address than this machine's: served, with a warning
    with viewer_server(QUARTZ, tmp_path, ["--host", "0.0.0.0"]) as (url, proc):
        assert url.startswith("http://0.0.0.0:")
        with urlopen(http_url(url.replace("0.0.0.0", "127.0.0.1"), "healthz"), timeout=10) as r:
            assert json.loads(r.read())["ok"]
        proc.terminate()
        assert "warning: --host 0.0.0.0" in proc.communicate(timeout=10)[1]


def test_embedded_viewer_for_notebooks(tmp_path: Path) -> None:
    from thinsection.apps.viewer import embed

    v = embed(QUARTZ, save_dir=tmp_path)
    try:
        assert f'src="{v.url}"' in v._repr_html_() and "?token=" in v.url
        with urlopen(http_url(v.url, "healthz"), timeout=10) as r:
            assert json.loads(r.read())["ok"]
        with connect(ws_url(v.url)) as ws:
            assert _recv(ws)["type"] == "hello"
            _ping(ws)
    finally:
        v.stop()
