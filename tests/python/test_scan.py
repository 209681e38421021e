"""The scanner protocol (thinsection.scale.scan, ``thinsection scan``): the store reads back with
ome-zarr's reader, angles are a real axis, labels and the grain table round-trip, a window
equals a capture of that window, a resume after lost tiles or a killed worker redoes
exactly what is missing, and bad input is one line with nothing written."""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import zarr

from thinsection import camera as C
from thinsection import rocks
from thinsection.apps.cli import main
from thinsection.scale.scan import PROTOCOLS, ScanError, load_protocol, read_table, scan, scan_scene
from thinsection.scale.slide import DONE, done_tiles
from thinsection.scene import Scene

SCENE = """title = "scan test"
[rock]
minerals = { quartz = 0.4, orthoclase = 0.35, albite = 0.25 }
twins = { albite = "albite" }
twin_spacing_um = 25
grain_size_um = 150
seed = 5
pixel_um = 4
[microscope]
na = 0.1
[wavelengths]
samples = 8
[film]
width = 96
height = 72
field_of_view_um = 288
[render]
method = "analytic"
supersample = 1
[camera]
sensor = "d5100"
seed = 4
"""
SMALL = """name = "two-by-two"
[[set]]
name = "xpl"
angles_deg = [0, 45]
[[set]]
name = "ppl"
analyzer = "out"
angles_deg = [10, 20]
"""


@pytest.fixture(scope="module")
def client():
    from thinsection.scale.cluster import connect

    with connect(workers=2, processes=False) as c:
        yield c


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> tuple[Path, Path]:
    d = tmp_path_factory.mktemp("scan")
    (d / "scene.toml").write_text(SCENE, encoding="utf-8")
    (d / "small.toml").write_text(SMALL, encoding="utf-8")
    return d / "scene.toml", d / "small.toml"


@pytest.fixture(scope="module")
def six(tmp_path_factory, files, client) -> Path:
    out = tmp_path_factory.mktemp("six") / "six.zarr"
    r = scan(files[0], out, "ppl-xpl-6", tile=32, client=client, progress="none")
    assert (r.images, r.tiles_per_image, r.rendered, r.skipped) == (12, 9, 12 * 9 + 9, 0)
    return out


@pytest.fixture(scope="module")
def small(tmp_path_factory, files, client) -> Path:
    out = tmp_path_factory.mktemp("small") / "small.zarr"
    scan(files[0], out, files[1], tile=32, client=client, progress="none")
    return out


def _plan(scene_file: Path, protocol) -> object:
    from thinsection.scale.scan import _plan as plan
    from thinsection.scale.slide import load_scene

    return plan(load_scene(scene_file, 32), load_protocol(protocol), 32)


def test_store_reads_back_with_ome_zarr_and_the_angle_is_a_real_axis(six):
    from ome_zarr.io import parse_url
    from ome_zarr.reader import Label, Multiscales, Reader

    for name in ("ppl", "xpl"):
        nodes = list(Reader(parse_url(str(six / name)))())
        image = nodes[0]
        assert any(isinstance(s, Multiscales) for s in image.specs)
        assert image.data[0].shape == (6, 3, 72, 96)
        ms = json.loads((six / name / "zarr.json").read_text())["attributes"]["ome"]["multiscales"][0]
        assert ms["axes"][0] == {"name": "angle", "type": "angle", "unit": "degree"}
        scale, translation = ms["datasets"][0]["coordinateTransformations"]
        angles = translation["translation"][0] + scale["scale"][0] * np.arange(6)
        np.testing.assert_allclose(angles, [0, 18, 36, 54, 72, 90])
        labels = {n.metadata["name"]: n for n in nodes if any(isinstance(s, Label) for s in n.specs)}
        assert set(labels) == {"grains", "twins", "minerals", "features"}
        minerals = labels["minerals"].metadata["properties"]
        assert {v.get("mineral") for v in minerals.values()} == {None, "albite", "orthoclase", "quartz"}
        assert labels["twins"].metadata["properties"][2]["meaning"] == "twin lamellae"
    root = json.loads((six / "zarr.json").read_text())["attributes"]["thinsection"]
    assert root["protocol"] == PROTOCOLS["ppl-xpl-6"].to_json()
    assert "Acevedo Zamora" in root["protocol"]["source"]


def test_labels_and_table_round_trip(six):
    ident = json.loads((six / "zarr.json").read_text())["attributes"]["thinsection"]
    whole = Scene.from_toml(ident["scene"]).to_dict()
    for k in ("window_x", "window_y", "window_width", "window_height"):
        whole["film"].pop(k)
    g = rocks.grains(Scene.from_dict(whole))
    grains = zarr.open_array(str(six / "xpl/labels/grains/0"))[0, 0]
    want = np.where(g.ids == rocks.NO_GRAIN, 0, g.ids.astype(np.int64) + 1)
    np.testing.assert_array_equal(grains, want)
    np.testing.assert_array_equal(zarr.open_array(str(six / "ppl/labels/grains/0"))[0, 0], want)
    rows = read_table(six)
    assert [int(r["label"]) for r in rows] == [e["id"] + 1 for e in g.table]
    minerals = zarr.open_array(str(six / "xpl/labels/minerals/0"))[0, 0]
    twins = zarr.open_array(str(six / "xpl/labels/twins/0"))[0, 0]
    by_label = {int(r["label"]): r for r in rows}
    for lab in np.unique(grains[grains > 0]):
        r = by_label[int(lab)]
        assert set(np.unique(minerals[grains == lab])) == {int(r["mineral_label"])}
        assert int(r["area_px"]) == int((grains == lab).sum())
        expect = 2 if r["twin"] else (1 if any(x["parent"] == r["id"] and x["twin"] for x in rows) else 0)
        assert set(np.unique(twins[grains == lab])) == {expect}
    assert sum(int(r["area_px"]) for r in rows) == int((grains > 0).sum())
    assert (twins == 2).any() and (twins == 1).any()  # the albite twins
    doc = json.loads((six / "grains.json").read_text())
    assert [e["area_px"] for e in doc["table"]] == [int(r["area_px"]) for r in rows]
    # Pyramid levels of labels take pixels, never means.
    lvl1 = zarr.open_array(str(six / "xpl/labels/grains/1"))[0, 0]
    np.testing.assert_array_equal(lvl1, grains[::2, ::2])


def test_a_window_of_the_store_equals_a_capture_of_that_window(six, files):
    plan = _plan(files[0], "ppl-xpl-6")
    for g, (x, y, w, h) in [(0, (20, 10, 50, 40)), (7, (0, 30, 96, 20)), (11, (60, 0, 36, 72))]:
        _, s, i, angle = plan.protocol.images()[g]
        frame = C.capture(scan_scene(plan, g, (x, y, w, h)), frame=g)
        stored = zarr.open_array(str(six / s.name / "0"))[i, :, y : y + h, x : x + w]
        np.testing.assert_array_equal(np.moveaxis(stored, 0, -1), frame.rgb)
        assert scan_scene(plan, g)["microscope"]["polarizer_deg"] == angle
    # The images differ: the angle turns the polars, and every image is its own exposure.
    xpl = zarr.open_array(str(six / "xpl/0"))[...]
    assert np.abs(xpl[0].astype(int) - xpl[3]).mean() > 5


def test_tiles_share_the_read_scene_and_store_what_a_full_read_records(six, files):
    """A tile's scene is the plan's scene with its polars and window changed by the core's
    quick update (read once per process, the rock's map and grains' optics shared across
    the protocol's images): the same scene as a full read of its TOML, and the store holds
    bit for bit what a capture of the fully read scene records, on every tile of an image
    of each set (a whole tile grid: the edges, the Bayer ring, the other images' tiles)."""
    import tomllib

    plan = _plan(files[0], "ppl-xpl-6")
    for g in (2, 9):
        _, s, i, angle = plan.protocol.images()[g]
        stored = zarr.open_array(str(six / s.name / "0"))[i]
        for ty in range(3):
            for tx in range(3):
                x, y, w, h = tx * 32, ty * 32, min(32, 96 - tx * 32), min(32, 72 - ty * 32)
                quick = scan_scene(plan, g, (x, y, w, h))
                data = tomllib.loads(plan.slide.scene_toml)
                data["microscope"].update(s.microscope(angle))
                data["film"].update(window_x=x, window_y=y, window_width=w, window_height=h)
                full = Scene.from_dict(data)
                assert quick == full and quick.to_toml() == full.to_toml()
                frame = C.capture(full, frame=g)
                np.testing.assert_array_equal(np.moveaxis(stored[:, y : y + h, x : x + w], 0, -1), frame.rgb)


def test_a_custom_protocol_file_and_its_sets(small):
    xpl = zarr.open_array(str(small / "xpl/0"))
    ppl = zarr.open_array(str(small / "ppl/0"))
    assert xpl.shape == (2, 3, 72, 96) and ppl.shape == (2, 3, 72, 96)
    ms = json.loads((small / "ppl" / "zarr.json").read_text())["attributes"]["ome"]["multiscales"][0]
    scale, translation = ms["datasets"][0]["coordinateTransformations"]
    assert (scale["scale"][0], translation["translation"][0]) == (10.0, 10.0)
    assert ppl[...].mean() > xpl[...].mean()  # plane-polarized light is brighter


def _tiles(store: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(store)): p.read_bytes()
        for p in sorted(store.rglob("*"))
        if p.is_file() and ".thinsection" not in p.parts and not p.name.startswith(".")
    }


def test_resume_after_lost_tiles_redoes_exactly_them(tmp_path, files, small, client):
    out = tmp_path / "r.zarr"
    scan(files[0], out, files[1], tile=32, client=client, progress="none")
    # As after killed workers: some markers gone (their tiles unwritten or half written).
    lost = sorted(done_tiles(out, 0))[::5]
    for a, ty, tx in lost:
        (out / DONE / "0" / f"{a}.{ty}.{tx}").unlink()
    assert (0, 0, 1) not in lost
    chunk = out / "xpl/0/c/0/0/0/1"  # image 0, tile row 0, column 1
    chunk.write_bytes(chunk.read_bytes()[:10])  # a truncated chunk: its marker no longer holds
    r = scan(files[0], out, files[1], tile=32, resume=True, client=client, progress="none")
    assert r.rendered == len(lost) + r.repaired and r.repaired >= 1
    assert _tiles(out) == _tiles(small)  # nothing lost, nothing duplicated: the same bytes
    log = [json.loads(x) for x in (out / ".thinsection/run-log.jsonl").read_text().splitlines()]
    second = [x for x in log if x.get("run") == log[-1]["run"] and "tile" in x and x["level"] == 0]
    keys = [tuple(x["tile"]) for x in second]
    assert len(keys) == len(set(keys)) == r.rendered


@pytest.mark.slow
def test_resume_after_killing_a_worker(tmp_path, files, small):
    """Two worker processes, one killed with SIGKILL mid-scan: Dask reruns its task, every
    tile is written once and the store equals the reference."""
    from distributed import Client, LocalCluster

    out = tmp_path / "k.zarr"
    with (
        LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address="127.0.0.1:0") as cluster,
        Client(cluster) as c,
    ):
        result = {}
        t = threading.Thread(
            target=lambda: result.update(r=scan(files[0], out, files[1], tile=32, client=c, progress="none"))
        )
        t.start()
        deadline = time.monotonic() + 120
        while not ((out / DONE / "0").is_dir() and len(done_tiles(out)) >= 3) and time.monotonic() < deadline:
            time.sleep(0.05)
        os.kill([w.process.pid for w in cluster.workers.values()][0], signal.SIGKILL)
        t.join(300)
        assert not t.is_alive()
    assert _tiles(out) == _tiles(small)


def _listing(d: Path) -> list[str]:
    return sorted(str(p.relative_to(d)) for p in d.rglob("*"))


def test_bad_input_is_one_line_and_writes_nothing(tmp_path, files, small, capsys):
    empty = tmp_path / "empty.toml"
    empty.write_text('[[set]]\nname = "xpl"\nangles_deg = []\n')
    grey = tmp_path / "grey.toml"
    grey.write_text(SCENE.replace('sensor = "d5100"', 'sensor = "d5100"\nwhite_balance = "grey"'))
    crystal = tmp_path / "crystal.toml"
    crystal.write_text("[specimen]\nmineral = 'quartz'\n")
    before = _listing(tmp_path)
    cases = [
        (["scan", str(files[0]), "-o", str(tmp_path / "a.zarr"), "--protocol", str(empty)], "has no images"),
        (["scan", str(files[0]), "-o", str(tmp_path / "a.zarr"), "--protocol", "ppl-xpl6"], "did you mean"),
        (["scan", str(grey), "-o", str(tmp_path / "a.zarr")], "white_balance = 'grey'"),
        (["scan", str(crystal), "-o", str(tmp_path / "a.zarr")], "no [rock]"),
        (["scan", str(files[0]), "-o", str(small), "--protocol", str(files[1])], "--resume"),
        (["scan", str(files[0]), "-o", str(small), "--protocol", "ppl-xpl-6", "--resume"], "another scan"),
        (["scan", str(files[0]), "-o", str(tmp_path / "a.zarr"), "--set", "camera.sensor=imx1"], "unknown sensor"),
    ]
    for argv, words in cases:
        assert main([*argv, "--progress", "none"]) == 1, argv
        err = capsys.readouterr().err.strip()
        assert words in err and "\n" not in err, (argv, err)
    assert _listing(tmp_path) == before
    with pytest.raises(ScanError, match="angles_deg"):
        load_protocol_text = tmp_path / "bad.toml"
        load_protocol_text.write_text('[[set]]\nname = "x"\nangles_deg = "0"\n')
        load_protocol(load_protocol_text)


def test_cli_scan_prints_a_summary(tmp_path, files, capsys):
    out = tmp_path / "cli.zarr"
    assert main(["scan", str(files[0]), "-o", str(out), "--protocol", str(files[1]), "--tile", "48",
                 "--workers", "1", "--progress", "none"]) == 0  # fmt: skip
    assert "4 images × 4 tiles" in capsys.readouterr().out
