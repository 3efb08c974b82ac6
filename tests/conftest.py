from pathlib import Path

import pytest
import torch

# Small networks gain nothing from intra-op threads, and on a busy machine extra threads spin.
torch.set_num_threads(1)

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"
D2_HALFCHEETAH = SHARED / "uid-official" / "TRAJ_h5_D2" / "HalfCheetah-v2"


@pytest.fixture(scope="session")
def d2_files() -> list[Path]:
    files = sorted(D2_HALFCHEETAH.glob("*.h5"))
    if len(files) != 4:
        pytest.skip(
            f"the UID authors' D2 files are not in {D2_HALFCHEETAH} (get them: uid demos fetch uid-official --out ../shared/data/uid-official)"
        )
    return files


@pytest.fixture(scope="session")
def d2_demos(d2_files, tmp_path_factory) -> Path:
    from uidil.data import import_uid_h5, save

    path = tmp_path_factory.mktemp("demos") / "d2.h5"
    save(import_uid_h5([str(f) for f in d2_files], task="HalfCheetah-v5"), path)
    return path


@pytest.fixture
def one_thread():
    """Tests that train networks ask for one torch thread (already the session's setting)."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)
