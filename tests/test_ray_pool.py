"""The Ray runner's parts that need no Ray: the scene-grouped queue, files shipped once,
written on the driver, and the install hint when Ray is missing."""

from __future__ import annotations

import builtins

import pytest

from experiments.ray_pool import FileShipper, RayMissingError, import_ray, write_shipped
from experiments.task_queue import GroupedQueue


def test_grouped_queue_keeps_a_worker_on_its_scene_then_takes_the_largest_group():
    tasks = [("a", 1), ("b", 2), ("b", 3), ("c", 4), ("b", 5), ("a", 6)]
    q = GroupedQueue(list(enumerate(tasks)), group=lambda t: t[0])
    first = q.pop(None)
    assert first[1][0] == "b"                      # the largest group: 3 tasks
    assert q.pop("b")[1] == ("b", 3)               # stays on its scene, in order
    assert q.pop("a")[1] == ("a", 1)
    assert q.pop("b")[1] == ("b", 5)
    assert q.pop("b")[1][0] == "a"                 # b is empty: the largest left
    q.push_front((1, ("b", 2)))                    # a retried task goes first
    assert q.pop(None)[1] == ("b", 2)
    assert len(q) == 1 and q.pop(None)[1] == ("c", 4)
    assert q.pop(None) is None and q.pop("c") is None


def test_file_shipper_sends_each_file_once_and_the_driver_writes_them(tmp_path):
    maps, videos = tmp_path / "w" / "maps", tmp_path / "w" / "videos"
    maps.mkdir(parents=True)
    shipper = FileShipper({"maps": maps, "videos": videos})  # videos never made
    (maps / "s1.png").write_bytes(b"png1")
    assert shipper.new_files() == {"maps/s1.png": b"png1"}
    assert shipper.new_files() == {}
    (maps / "s2.json").write_text("{}")
    files = shipper.new_files()
    assert files == {"maps/s2.json": b"{}"}
    driver = tmp_path / "run" / "maps"
    write_shipped({"maps/s1.png": b"png1", **files, "videos/v.gif": b"gif"},
                  {"maps": str(driver), "videos": None})
    assert sorted(p.name for p in driver.iterdir()) == ["s1.png", "s2.json"]
    write_shipped({"maps/s1.png": b"other"}, {"maps": str(driver)})
    assert (driver / "s1.png").read_bytes() == b"png1"  # an existing file is kept


def test_missing_ray_names_the_install_command(monkeypatch):
    real = builtins.__import__

    def no_ray(name, *args, **kwargs):
        if name == "ray" or name.startswith("ray."):
            raise ImportError("No module named 'ray'")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_ray)
    with pytest.raises(RayMissingError, match=r"pip install -e '\.\[ray\]'"):
        import_ray()
