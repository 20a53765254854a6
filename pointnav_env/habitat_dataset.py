"""Habitat PointNav datasets as Habitat reads them: split files, per-scene ``content/`` files,
``{split}`` templates, scene-id resolution against a scenes folder, ``CONTENT_SCENES``.

The names follow habitat-lab's ``PointNavDatasetV1`` (the facts are listed in
``shared/REFERENCE.md`` section 10):

* ``data_path`` (Habitat's ``DATASET.DATA_PATH``) is an episode file, or a template with
  ``{split}`` that ``split`` fills (``data/datasets/pointnav/gibson/v1/{split}/{split}.json.gz``).
* When a ``content/`` folder lies beside that file (Habitat's ``content_scenes_path``,
  ``{data_path}/content/{scene}.json.gz``), the episodes are read from the per-scene files in
  it, the split file's own list (usually empty) included.
* ``content_scenes`` (Habitat's ``CONTENT_SCENES``) keeps the scenes named, ``"*"`` for all;
  a scene's name is its file name without extensions (``Allensville`` for
  ``gibson/Allensville.glb``).
* ``scene_id`` resolves as Habitat resolves it: a leading ``data/scene_datasets/`` is
  stripped and the rest joined to ``scenes_dir`` (``SCENES_DIR``).

Episode ids are Habitat's; those read from ``content/`` files are prefixed with the scene
name (``Allensville/12``), since Habitat's ids repeat across scenes.

Frames: a Habitat file's positions are in its scene file's own frame (Y up). Such a dataset
is played with the scenes read by :data:`~pointnav_env.scene_sets.HABITAT_FILES` (the file's
frame kept, scans repaired); the episode files this project writes for its own scenes use
its own frame (floor shifted to z = 0). :func:`episode_scene_frame` tells which is which.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from pointnav_env.episode_io import METADATA_KEY, load_episodes, read_episode_file
from pointnav_env.episode_types import EpisodeFileError, PointNavEpisode
from pointnav_env.scene_sets import is_house_id

DEFAULT_SCENE_PATH_PREFIX = "data/scene_datasets/"
ALL_SCENES = "*"
SCENE_FRAME_KEY = "scene_frame"
"""Key in an episode file's metadata block: ``"habitat"`` (positions in the scene file's own
frame, as Habitat's files) or ``"world"`` (this project's frame: floor shifted to z = 0)."""


class MissingScenesError(FileNotFoundError):
    """Scene files that an episode file names are not on disk; ``missing`` lists them."""

    def __init__(self, message: str, missing: Sequence[str]) -> None:
        super().__init__(message)
        self.missing = list(missing)


@dataclass(frozen=True)
class HabitatDataset:
    """Episodes read from a dataset path, with where they came from.

    Attributes:
        episodes: in OUR frame (Z up), scene ids resolved to paths.
        path: the split or episode file read.
        content_files: the per-scene files read (empty without a ``content/`` folder).
        scene_frame: ``"habitat"`` or ``"world"`` (see :data:`SCENE_FRAME_KEY`).
    """

    episodes: list[PointNavEpisode]
    path: Path
    content_files: tuple[Path, ...]
    scene_frame: str


def resolve_data_path(data_path: str | Path, split: str | None = None) -> Path:
    """``data_path`` with ``{split}`` filled in (Habitat's ``DATA_PATH`` template)."""
    text = str(data_path)
    if "{split}" in text:
        if not split:
            raise ValueError(f"episode path {text!r} has a {{split}} template: give the split "
                             "(--split train|val|..., or split=... to gym.make)")
        text = text.replace("{split}", split)
    return Path(text)


def scene_name(scene_id: str) -> str:
    """Habitat's scene name: the file name without its extensions (``a/B.glb`` -> ``B``)."""
    return Path(scene_id).name.split(".")[0]


def resolve_scene_id(scene_id: str, scenes_dir: str | Path | None) -> str:
    """A scene id as Habitat resolves it: ``data/scene_datasets/`` stripped, the rest joined
    to ``scenes_dir``. Procedural ids (``house/<seed>``) and ids without a scenes folder stay
    as they are."""
    if is_house_id(scene_id) or scenes_dir is None:
        return scene_id
    rest = scene_id[len(DEFAULT_SCENE_PATH_PREFIX):] \
        if scene_id.startswith(DEFAULT_SCENE_PATH_PREFIX) else scene_id
    return str(Path(scenes_dir) / rest)


def _content_files(content: Path, wanted: Sequence[str]) -> list[Path]:
    available = {p.name[:-len(".json.gz")]: p for p in sorted(content.glob("*.json.gz"))}
    if not available:
        raise EpisodeFileError(f"{content}: the content folder holds no <scene>.json.gz files")
    if ALL_SCENES in wanted:
        return list(available.values())
    unknown = [s for s in wanted if s not in available]
    if unknown:
        raise EpisodeFileError(f"content scenes {unknown} are not in {content} (it has "
                               f"{len(available)}: {', '.join(list(available)[:12])}"
                               f"{', ...' if len(available) > 12 else ''})")
    return [available[s] for s in wanted]


def episode_scene_frame(doc: dict, habitat_layout: bool) -> str:
    """The frame a file's positions are in: what its metadata block declares
    (:data:`SCENE_FRAME_KEY`), else ``"habitat"`` for a dataset laid out as Habitat's
    (``habitat_layout``: a scenes folder given, or ``content/`` files) and ``"world"``
    otherwise (the episode files this project writes for its own scenes)."""
    meta = doc.get(METADATA_KEY)
    declared = meta.get(SCENE_FRAME_KEY) if isinstance(meta, dict) else None
    return str(declared or ("habitat" if habitat_layout else "world"))


def load_dataset(data_path: str | Path, scenes_dir: str | Path | None = None,
                 split: str | None = None, content_scenes: Sequence[str] = (ALL_SCENES,),
                 check_scenes: bool = True) -> HabitatDataset:
    """Read a PointNav dataset the way Habitat does (see the module docstring).

    Raises:
        FileNotFoundError: the split file is missing.
        EpisodeFileError: a corrupt file, a bad episode, unknown content scenes, or no
            episode at all (naming the files read).
        MissingScenesError: ``check_scenes`` and scene files the episodes name are missing
            (all of them listed, with the folder searched).
    """
    path = resolve_data_path(data_path, split)
    doc = read_episode_file(path)
    content = path.parent / "content"
    frame = episode_scene_frame(doc, scenes_dir is not None or content.is_dir())
    episodes = load_episodes(path, allow_empty=True)
    files: list[Path] = []
    if content.is_dir():
        files = _content_files(content, content_scenes)
        for f in files:
            name = f.name[:-len(".json.gz")]
            episodes += [dataclasses.replace(e, episode_id=f"{name}/{e.episode_id}")
                         for e in load_episodes(f, allow_empty=True)]
    elif ALL_SCENES not in content_scenes:
        episodes = [e for e in episodes if scene_name(e.scene_id) in set(content_scenes)]
    if not episodes:
        read = ", ".join(str(p) for p in [path, *files][:5])
        raise EpisodeFileError(
            f"no episodes in {read}" + (f" for content scenes {list(content_scenes)}"
                                        if ALL_SCENES not in content_scenes else "")
            + ("" if content.is_dir() else
               f"; a Habitat split whose episodes live in per-scene files needs them in "
               f"{content}/<scene>.json.gz"))
    episodes = [dataclasses.replace(e, scene_id=resolve_scene_id(e.scene_id, scenes_dir))
                for e in episodes]
    if check_scenes:
        check_scene_files(episodes, scenes_dir)
    return HabitatDataset(episodes, path, tuple(files), frame)


def check_scene_files(episodes: Sequence[PointNavEpisode],
                      scenes_dir: str | Path | None = None) -> None:
    """Raise :class:`MissingScenesError` listing every scene file the episodes name that
    is not on disk (procedural ``house/<seed>`` ids need none)."""
    wanted = sorted({e.scene_id for e in episodes if not is_house_id(e.scene_id)})
    missing = [s for s in wanted if not Path(s).is_file()]
    if missing:
        where = (f"the scenes folder {Path(scenes_dir).resolve()} (--scenes-dir)" if scenes_dir
                 else f"paths relative to {Path.cwd()} (give the folder with --scenes-dir)")
        listing = "\n".join(f"  {m}" for m in missing[:20])
        more = f"\n  ... and {len(missing) - 20} more" if len(missing) > 20 else ""
        raise MissingScenesError(f"{len(missing)} of {len(wanted)} scene files named by the "
                                 f"episodes are missing, searched in {where}:\n{listing}{more}",
                                 missing)
