"""Tests of the Sweet Home 3D catalog loader (pointnav_env.scenes.sweethome).

They use the installed catalog (Debian package ``sweethome3d-furniture``); without it they
skip, except under CI, where ``test_catalog_installed_in_ci`` fails instead.
"""

from __future__ import annotations

import dataclasses
import os
import pickle
import time
from pathlib import Path

import numpy as np
import pytest

from pointnav_env.scenes import sweethome as sh
from pointnav_env.scenes.furniture_model import FurnitureModel
from pointnav_env.scenes.scene import FURNITURE_CATEGORIES
from pointnav_env.scenes.sweethome import (
    ModelLoadError,
    SweetHomeCatalog,
    classify,
    parse_properties,
)

needs_catalog = pytest.mark.skipif(
    not SweetHomeCatalog.available(),
    reason="Sweet Home 3D catalog not installed (apt-get install -y sweethome3d-furniture)")

BED = "Scopia#bed1"  # a double bed with a tall headboard, 16k triangles
ROTATED_SOFA = "Scopia#beige_sofa_2seats"  # has a modelRotation
SMALL = "Blend Swap CC-0#bedsideTable2"


@pytest.fixture(scope="module")
def catalog(tmp_path_factory) -> SweetHomeCatalog:
    return SweetHomeCatalog.open(cache_dir=tmp_path_factory.mktemp("sh3d_cache"))


def _fresh(catalog: SweetHomeCatalog) -> SweetHomeCatalog:
    """A catalog sharing the entries and the disk cache, with an empty memory cache."""
    return SweetHomeCatalog(list(catalog.entries), catalog.libraries, catalog.excluded,
                            catalog.catalog_dir, catalog.cache_dir)


def _raw(name: str, category: str = "Living room", size=(0.8, 0.6, 0.8), **kw) -> sh.RawEntry:
    fields = dict(id=f"test#{name}", name=name, sh3d_category=category, tags=(),
                  width=size[0], depth=size[1], height=size[2], elevation=0.0,
                  door_or_window=False, light=False, creator="me", model="m/m.obj",
                  rotation=None)
    fields.update(kw)
    return sh.RawEntry(**fields)


# --- no catalog needed ---------------------------------------------------------------------

def test_catalog_installed_in_ci():
    if not os.environ.get("CI"):
        pytest.skip("only asserted under CI, where the catalog must be installed")
    assert SweetHomeCatalog.available(), (
        f"no Sweet Home 3D catalog in {sh.DEFAULT_CATALOG_DIR}: CI must "
        "'apt-get install -y sweethome3d-furniture'")


def test_parse_properties_handles_java_syntax():
    text = ("# comment\n! other comment\nid#1=Lib#a\nname#1 = Caf\\u00e9 table\n"
            "tags#1=one, \\\n    two\nwidth#1:12.5\nempty#1=\n")
    p = parse_properties(text)
    assert p["id#1"] == "Lib#a"
    assert p["name#1"] == "Café table"
    assert p["tags#1"] == "one, two"
    assert p["width#1"] == "12.5"
    assert p["empty#1"] == ""


@pytest.mark.parametrize("name, category, kw, expected", [
    ("Bedside table", "Bedroom", {}, "nightstand"),
    ("Coffee table", "Living room", {}, "coffee_table"),
    ("Table", "Living room", {}, "table"),
    ("Desk", "Office", {}, "desk"),
    ("Corner sofa", "Living room", {}, "sofa"),
    ("Couch", "Living room", {}, "sofa"),
    ("Armchair", "Office", {}, "armchair"),
    ("Oak chair", "Living room", {}, "chair"),
    ("Bunk bed", "Bedroom", {"size": (1.1, 2.0, 1.6)}, "bed"),
    ("Wardrobe", "Bedroom", {"size": (1.0, 0.6, 2.0)}, "wardrobe"),
    ("Cupboard", "Bedroom", {"size": (1.0, 0.4, 1.5)}, "wardrobe"),
    ("Lower cabinet", "Kitchen", {"size": (0.6, 0.6, 0.88)}, "kitchen_counter"),
    ("Refrigerator", "Kitchen", {"size": (0.9, 0.9, 1.7)}, "fridge"),
    ("Toilets unit", "Bathroom", {}, "toilet"),
    ("Bath", "Bathroom", {"size": (1.8, 0.7, 0.65)}, "bathtub"),
    ("Washbasin", "Bathroom", {}, "sink"),
    ("Yucca", "Living room", {"size": (1.0, 1.0, 1.8)}, "plant"),
    ("TV stand", "Living room", {}, "tv_stand"),
    ("Shelves", "Living room", {"size": (0.8, 0.4, 0.8)}, "shelf"),
    ("Shelves", "Bedroom", {"size": (1.0, 0.4, 1.9)}, "bookcase"),
    ("Grand piano", "Living room", {"size": (1.3, 1.7, 1.0)}, "misc"),
    ("Futon", "Bedroom", {"size": (1.4, 2.1, 0.18), "tags": ("Bed",)}, "bed"),
])
def test_classify_maps_names_and_tags(name, category, kw, expected):
    assert classify(_raw(name, category, **kw))[0] == expected


@pytest.mark.parametrize("name, category, kw, reason", [
    ("Door", "Doors and windows", {"door_or_window": True}, "door or window"),
    ("Screen door", "Doors and windows", {}, "door or window"),
    ("Female", "Characters", {}, "person"),
    ("Bench", "Exterior", {}, "outdoor object"),
    ("Upper cabinet", "Kitchen", {"elevation": 1.45}, "mounted above the floor"),
    ("Coffee cup", "Kitchen", {"size": (0.08, 0.08, 0.1)}, "too small"),
    ("Chessboard", "Bedroom", {"size": (0.3, 0.3, 0.08)}, "too small"),
    ("Hanging light", "Lights", {"light": True, "size": (0.4, 0.4, 0.9)}, "light fixture"),
    ("Toaster", "Kitchen", {"size": (0.27, 0.15, 0.17)}, "unmapped and not furniture-sized"),
    ("Suit", "Bedroom", {"size": (0.44, 0.12, 0.6), "tags": ("Clothes",)}, "small object"),
    ("Sleeping bag", "Bedroom", {"size": (0.9, 2.0, 0.1), "tags": ("Camping", "Bed")},
     "outdoor object"),
    ("TV", "Living room", {}, "not furniture"),
])
def test_classify_excludes(name, category, kw, reason):
    assert classify(_raw(name, category, **kw)) == (None, reason)


def test_floor_lamp_is_kept():
    assert classify(_raw("Lamp", "Lights", size=(0.4, 0.6, 1.43), light=True))[0] == "lamp"


def test_missing_catalog_names_the_path_and_the_fix(tmp_path):
    missing = tmp_path / "no_such_catalog"
    with pytest.raises(FileNotFoundError, match="no_such_catalog") as info:
        SweetHomeCatalog.open(missing)
    assert "apt-get install -y sweethome3d-furniture" in str(info.value)
    assert "catalog_path=" in str(info.value)
    assert not SweetHomeCatalog.available(missing)


def test_cache_dir_follows_the_env_var(monkeypatch, tmp_path):
    monkeypatch.setenv(sh.CACHE_ENV_VAR, str(tmp_path))
    assert sh.default_cache_dir() == tmp_path / "sweethome3d"
    monkeypatch.delenv(sh.CACHE_ENV_VAR)
    assert sh.default_cache_dir() == Path.home() / ".cache" / "indopointnav" / "sweethome3d"


# --- the installed catalog -----------------------------------------------------------------

@needs_catalog
def test_entries_parsed(catalog):
    assert len(catalog.entries) + len(catalog.excluded) > 700  # 795 without Reallusion
    assert len(catalog.entries) >= 200
    assert "Reallusion" not in catalog.libraries
    assert set(catalog.libraries) == {"BlendSwap-CC-0", "BlendSwap-CC-BY", "KatorLegaz",
                                      "Scopia"}
    ids = [e.id for e in catalog.entries]
    assert len(set(ids)) == len(ids)
    for e in catalog.entries:
        assert e.category in FURNITURE_CATEGORIES
        assert e.room_types and set(e.room_types) <= set(sh.ROOM_TYPES)
        assert max(e.width, e.depth) >= sh.MIN_FOOTPRINT and e.height >= sh.MIN_HEIGHT
        assert e.placement in ("wall", "corner", "center")
        assert e.zip_path.exists() and not e.model_path_in_zip.startswith("/")
    assert not any(e.sh3d_category in ("Doors and windows", "Characters") for e in
                   catalog.entries)


@needs_catalog
def test_categories_mapped(catalog):
    for category, at_least in [("bed", 10), ("table", 10), ("chair", 20), ("sofa", 10),
                               ("wardrobe", 3), ("armchair", 5), ("plant", 5),
                               ("kitchen_counter", 3), ("fridge", 2), ("toilet", 2),
                               ("sink", 3), ("bathtub", 1), ("nightstand", 1),
                               ("bookcase", 3), ("desk", 3), ("coffee_table", 2)]:
        assert len(catalog.entries_for(category)) >= at_least, category
    assert catalog.get(SMALL).category == "nightstand"
    assert all(e.blocks_view for e in catalog.entries_for("wardrobe"))
    assert all(e.placement == "center" for e in catalog.entries_for("table"))
    assert all(e.placement == "wall" for e in catalog.entries_for("bed"))
    assert "bedroom" in catalog.get(BED).room_types
    only = catalog.entries_for("chair", libraries=["Scopia"])
    assert only and all(e.library == "Scopia" for e in only)


@needs_catalog
def test_licenses(catalog):
    by_lib = {e.library: e.license for e in catalog.entries}
    assert by_lib["BlendSwap-CC-0"] == "CC0"
    assert by_lib["BlendSwap-CC-BY"] == "CC-BY 3.0"
    assert by_lib["Scopia"] == "CC-BY 3.0"
    assert by_lib["KatorLegaz"] == "CC-BY 3.0 US"
    rec = catalog.get(BED).license_record
    assert (rec.asset, rec.creator, rec.license) == (BED, "Scopia", "CC-BY 3.0")
    assert rec.source == "Sweet Home 3D furniture library Scopia"


@needs_catalog
def test_unknown_library_is_refused():
    with pytest.raises(ValueError, match="Scopia"):
        SweetHomeCatalog.open(libraries=["NoSuchLibrary"])
    assert SweetHomeCatalog.open(libraries=["scopia"]).libraries == ["Scopia"]


def _max_height_in_band(model: FurnitureModel, back: bool) -> float:
    v = model.mesh.vertices
    band = v[:, 1] > model.depth / 4 if back else v[:, 1] < -model.depth / 4
    return float(v[band, 2].max())


@needs_catalog
@pytest.mark.parametrize("entry_id", [BED, ROTATED_SOFA])
def test_loaded_model_follows_the_frame(catalog, entry_id):
    entry = catalog.get(entry_id)
    model = catalog.load(entry)
    mesh = model.mesh
    lo, hi = mesh.bounds
    np.testing.assert_allclose((lo[:2] + hi[:2]) / 2, 0.0, atol=1e-5)  # footprint centred
    assert abs(lo[2]) < 1e-6  # on the floor
    np.testing.assert_allclose(mesh.extents, [entry.width, entry.depth, entry.height],
                               rtol=0.01)
    # the back (headboard, backrest) is at +Y, the front faces -Y
    assert _max_height_in_band(model, back=True) > _max_height_in_band(model, back=False) + 0.2
    assert model.category == entry.category and model.source == entry.id
    assert model.license == entry.license_record
    vc = np.asarray(mesh.visual.vertex_colors)
    assert vc.shape == (len(mesh.vertices), 4) and vc.dtype == np.uint8
    assert len(np.unique(vc[:, :3], axis=0)) > 1 and (vc[:, 3] == 255).all()
    if len(mesh.faces) <= sh.FLAT_SHADING_MAX_FACES:  # unmerged: flat shading
        assert len(mesh.vertices) == 3 * len(mesh.faces)


@needs_catalog
def test_cache_round_trip_and_warm_load(catalog):
    entry = catalog.get(SMALL)
    path = sh._cache_path(catalog.cache_dir, entry, sh._cache_key(entry))
    path.unlink(missing_ok=True)
    cold = _fresh(catalog)
    t0 = time.perf_counter()
    first = cold.load(entry)
    cold_s = time.perf_counter() - t0
    assert cold.load(entry) is first  # memory LRU
    assert path.exists() and not list(catalog.cache_dir.glob("*.tmp"))
    with np.load(path) as z:
        assert z["vertices"].dtype == np.float32 and z["faces"].dtype == np.int32
        assert z["colors"].dtype == np.uint8 and int(z["version"]) == sh.PROCESSING_VERSION
    warm_times = []
    for _ in range(5):
        warm = _fresh(catalog)
        t0 = time.perf_counter()
        again = warm.load(entry)
        warm_times.append(time.perf_counter() - t0)
    np.testing.assert_array_equal(again.mesh.vertices, first.mesh.vertices)
    np.testing.assert_array_equal(again.mesh.faces, first.mesh.faces)
    np.testing.assert_array_equal(again.mesh.visual.vertex_colors,
                                  first.mesh.visual.vertex_colors)
    warm_s = float(np.median(warm_times))
    print(f"cold {cold_s * 1e3:.1f} ms, warm {warm_s * 1e3:.2f} ms")
    assert warm_s < cold_s / 2
    assert warm_s < 0.05  # about 1 ms here; generous for a loaded CI machine


@needs_catalog
@pytest.mark.parametrize("damage", ["garbage", "truncated", "stale_key"])
def test_corrupt_cache_file_is_rebuilt(catalog, damage):
    entry = catalog.get(SMALL)
    reference = _fresh(catalog).load(entry)
    key = sh._cache_key(entry)
    path = sh._cache_path(catalog.cache_dir, entry, key)
    if damage == "garbage":
        path.write_bytes(b"this is not an npz file")
    elif damage == "truncated":
        path.write_bytes(path.read_bytes()[:200])
    else:
        sh._write_cache(path, key + "|other", np.asarray(reference.mesh.vertices, np.float32),
                        np.asarray(reference.mesh.faces, np.int32),
                        np.asarray(reference.mesh.visual.vertex_colors, np.uint8))
    rebuilt = _fresh(catalog).load(entry)
    np.testing.assert_array_equal(rebuilt.mesh.vertices, reference.mesh.vertices)
    assert sh._read_cache(path, key) is not None  # the file was written again, valid


@needs_catalog
def test_broken_entry_is_recorded_not_fatal(catalog):
    cat = _fresh(catalog)
    good = cat.get(SMALL)
    broken = dataclasses.replace(good, id="Test#broken", model_path_in_zip="nope/nope.obj")
    cat.entries.append(broken)
    with pytest.warns(RuntimeWarning, match="Test#broken"):
        with pytest.raises(ModelLoadError, match="nope/nope.obj"):
            cat.load(broken)
    assert [fid for fid, _ in cat.failures] == ["Test#broken"]
    assert "nope/nope.obj" in cat.failures[0][1]
    assert broken not in cat.entries and broken not in cat.entries_for("nightstand")
    assert cat.try_load(broken) is None and len(cat.failures) == 1  # recorded once
    assert isinstance(cat.load(good), FurnitureModel)  # the rest still works


@needs_catalog
def test_decimation_keeps_the_frame(catalog, monkeypatch):
    """The decimation path with a stand-in simplifier (fast_simplification is optional)."""
    def halve(v, f, target_reduction):
        return v, f[::2]

    from pointnav_env.scenes.sweethome import processing

    monkeypatch.setattr(processing, "_decimator", lambda: halve)
    monkeypatch.setattr(processing, "MAX_FACES", 100)
    entry = catalog.get(SMALL)
    v, f, c = sh.process_model(entry)
    full = sh._clean(*sh._read_obj(sh.zipfile.ZipFile(entry.zip_path),
                                   entry.model_path_in_zip))[1]
    assert len(f) < len(full)
    assert v.dtype == np.float32 and f.dtype == np.int32 and c.shape == (len(v), 4)
    np.testing.assert_allclose(np.ptp(v, axis=0), [entry.width, entry.depth, entry.height],
                               rtol=1e-4)


@needs_catalog
def test_prebuild_cli_and_pickle(catalog, capsys):
    cat = _fresh(catalog)
    cat.entries = [cat.get(SMALL), cat.get(BED)]
    assert sh.prebuild_cache(cat, progress=False) == []
    assert sh.main(["--list", "--cache-dir", str(catalog.cache_dir)]) == 0
    out = capsys.readouterr().out
    assert "nightstand" in out and "total" in out and "door or window" in out
    clone = pickle.loads(pickle.dumps(cat))
    assert clone.load(clone.get(SMALL)).category == "nightstand"
    cat.close()
    cat.close()  # idempotent
