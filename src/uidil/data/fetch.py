"""Downloading the UID authors' demonstration files (``uid demos fetch uid-official``), checked by checksum.

The UID paper's MuJoCo demonstrations are published in the authors' repository,
https://github.com/yunke-wang/UID, folder ``imitation_data/`` (D1: RL checkpoints ``_t1`` .. ``_t4``; D2: Gaussian
action noise ``_normal0.00`` .. ``_normal0.60``). uidil does not ship them; this module fetches the HalfCheetah and
Walker2d files into a folder laid out like ``imitation_data/`` and checks every file's SHA-256 against the
values below (measured on the files the paper's reproduction in ``results/`` used).
"""

from __future__ import annotations

import os
import urllib.error
import urllib.request
from collections.abc import Callable
from pathlib import Path

from uidil.errors import UidError
from uidil.runs import file_sha256

#: the authors' repository at the commit that added the demonstration files
UID_OFFICIAL_URL = (
    "https://raw.githubusercontent.com/yunke-wang/UID/d0685ea986ea530cad0d4ba45b11b7f4366d234d/imitation_data/"
)
UID_OFFICIAL_PAGE = "https://github.com/yunke-wang/UID/tree/main/imitation_data"

#: relative path -> (SHA-256, bytes)
UID_OFFICIAL: dict[str, tuple[str, int]] = {
    "TRAJ_h5_D1/HalfCheetah-v2/HalfCheetah-v2_TRAJ-N1000_t1.h5": (
        "532cc278e116d3702d49701415880c5289840e5eb239cad5ec4b773257c47a1e",
        184208,
    ),
    "TRAJ_h5_D1/HalfCheetah-v2/HalfCheetah-v2_TRAJ-N1000_t2.h5": (
        "dcbf6246f4e303f8fbe4c83f62d7bee57b5ddb3a820275c175387beb3d915215",
        184208,
    ),
    "TRAJ_h5_D1/HalfCheetah-v2/HalfCheetah-v2_TRAJ-N1000_t3.h5": (
        "8a5771d5877f9b8be2517739150384e0d44cde6496155e84eed9547e24634785",
        184208,
    ),
    "TRAJ_h5_D1/HalfCheetah-v2/HalfCheetah-v2_TRAJ-N1000_t4.h5": (
        "68b78f25a5084d52ef53dad1c0dee24d917273d35114eab790572c5ae559b7db",
        184208,
    ),
    "TRAJ_h5_D1/Walker2d-v2/Walker2d-v2_TRAJ-N1000_t1.h5": (
        "fe698b90b8104a8d1400c4a512711f6c1348a0372d07f842f4f19bf8c99257aa",
        189312,
    ),
    "TRAJ_h5_D1/Walker2d-v2/Walker2d-v2_TRAJ-N1000_t2.h5": (
        "014d299376133368b2a5663c99ff6be658cd51d2face5163c69aa490363cefc6",
        184208,
    ),
    "TRAJ_h5_D1/Walker2d-v2/Walker2d-v2_TRAJ-N1000_t3.h5": (
        "d99e92fedeb59b1deb4e03fb3d5155939d0826c337240660387e3558413b8c9a",
        184208,
    ),
    "TRAJ_h5_D1/Walker2d-v2/Walker2d-v2_TRAJ-N1000_t4.h5": (
        "324466d1a8526b5fa5d8f7229ef58a9631c8bbb988da3e41b5a8c1c083ffc7d6",
        330816,
    ),
    "TRAJ_h5_D2/HalfCheetah-v2/HalfCheetah-v2_TRAJ-N1000_normal0.00.h5": (
        "c7a77f5473a2ac1cce38e93f2dc716f8f5b3c7a92a505c522b09499d1a6b9c17",
        1728208,
    ),
    "TRAJ_h5_D2/HalfCheetah-v2/HalfCheetah-v2_TRAJ-N1000_normal0.25.h5": (
        "797e5967e236e7493b3db3218c6b43e20e02bff747d1ab7262a1bad0be0c3b76",
        204208,
    ),
    "TRAJ_h5_D2/HalfCheetah-v2/HalfCheetah-v2_TRAJ-N1000_normal0.40.h5": (
        "29e7c06058ab94118d87d74f2cf765bd78cf06080d569f0c763fac6a36dd6c0a",
        204208,
    ),
    "TRAJ_h5_D2/HalfCheetah-v2/HalfCheetah-v2_TRAJ-N1000_normal0.60.h5": (
        "369651d4a43d1c8f14beac53370d9679ae1ad9530e5b481265d0024fa34ae712",
        204208,
    ),
    "TRAJ_h5_D2/Walker2d-v2/Walker2d-v2_TRAJ-N1000_normal0.00.h5": (
        "ad314f4c9647eca67cb1f6e6e643889d79b6e92cf09e58e9f003324f235f9d8a",
        1728208,
    ),
    "TRAJ_h5_D2/Walker2d-v2/Walker2d-v2_TRAJ-N1000_normal0.25.h5": (
        "31e3a6369b1c1a9758e70fb9bd26712554c364f57e8959a7db23cfe0ddaa9719",
        204208,
    ),
    "TRAJ_h5_D2/Walker2d-v2/Walker2d-v2_TRAJ-N1000_normal0.40.h5": (
        "cf088d221b4983516bc5fe96a3d8471039fcda757b81d9da604f6e835c6695f7",
        215576,
    ),
    "TRAJ_h5_D2/Walker2d-v2/Walker2d-v2_TRAJ-N1000_normal0.60.h5": (
        "43850bfbfe1398ad36049b64a9d4fd821060d235b02ddd6b6b7a0f9094a5b6a3",
        265360,
    ),
}

#: the sets ``uid demos fetch`` knows: name -> (base URL, manifest, where a person finds them)
SETS: dict[str, tuple[str, dict[str, tuple[str, int]], str]] = {
    "uid-official": (UID_OFFICIAL_URL, UID_OFFICIAL, UID_OFFICIAL_PAGE),
}


def fetch(
    name: str,
    out: str | os.PathLike,
    base_url: str | None = None,
    timeout: float = 30.0,
    on_file: Callable[[str, str], None] | None = None,
) -> list[Path]:
    """Download the set ``name`` into ``out`` (its files under their relative paths), checking each file's
    SHA-256 and size; a file already there with the right checksum is kept, one with another is refused
    (never overwritten). ``base_url`` replaces the set's URL (a mirror, or a ``file://`` folder).
    ``on_file(path, what)`` hears ``"fetched"`` / ``"present"`` per file. Returns the files' paths."""
    from uidil.errors import unknown_name

    if name not in SETS:
        raise unknown_name("demonstration set to fetch", name, list(SETS))
    url, manifest, page = SETS[name]
    base = (base_url or url).rstrip("/") + "/"
    root = Path(out)
    if root.exists() and not root.is_dir():
        raise UidError(f"--out {root} is a file, not a folder")
    made: list[Path] = []  # folders this call created, removed again if they are still empty when it fails
    try:
        return _fetch_files(manifest, root, base, page, timeout, on_file, made)
    except BaseException:
        for d in reversed(made):
            try:
                d.rmdir()  # only an empty folder
            except OSError:
                pass
        raise


def _fetch_files(
    manifest: dict[str, tuple[str, int]],
    root: Path,
    base: str,
    page: str,
    timeout: float,
    on_file: Callable[[str, str], None] | None,
    made: list[Path],
) -> list[Path]:
    done: list[Path] = []
    for rel, (digest, size) in manifest.items():
        dest = root / rel
        if dest.exists():
            if file_sha256(dest) != digest:
                raise UidError(
                    f"{dest} exists but is not the published file (its SHA-256 differs); move it away and fetch again"
                )
            done.append(dest)
            if on_file:
                on_file(rel, "present")
            continue
        missing = [p for p in (dest.parent, *dest.parent.parents) if not p.exists()]
        dest.parent.mkdir(parents=True, exist_ok=True)
        made.extend(reversed(missing))  # outermost first
        tmp = dest.with_name(f".{dest.name}.{os.getpid()}.part")
        try:
            try:
                with urllib.request.urlopen(base + rel, timeout=timeout) as r, open(tmp, "wb") as f:
                    declared = r.headers.get("Content-Length") if hasattr(r, "headers") else None
                    if declared is not None and declared.isdigit() and int(declared) != size:
                        raise UidError(
                            f"{base + rel} is not the published file ({declared} bytes announced, expected "
                            f"{size}); nothing was downloaded"
                        )
                    got_bytes = 0
                    while block := r.read(1 << 20):
                        got_bytes += len(block)
                        if got_bytes > size:  # a mirror's file larger than the published one: stop reading it
                            raise UidError(
                                f"{base + rel} is not the published file (more than its {size} bytes); nothing was kept"
                            )
                        f.write(block)
            except (urllib.error.URLError, OSError, ValueError) as exc:
                reason = getattr(exc, "reason", None) or exc
                raise UidError(
                    f"cannot download {base + rel} ({reason}); without a network, copy the files of "
                    f"{page} into {root} by hand (same layout)"
                ) from None
            got = file_sha256(tmp)
            if got != digest or tmp.stat().st_size != size:
                raise UidError(
                    f"{base + rel} is not the published file (SHA-256 {got[:12]}..., {tmp.stat().st_size} "
                    f"bytes; expected {digest[:12]}..., {size}); nothing was kept"
                )
            os.replace(tmp, dest)
        finally:
            tmp.unlink(missing_ok=True)
        done.append(dest)
        if on_file:
            on_file(rel, "fetched")
    return done
