"""The garment-type classifier (``garment_ops.learn.classify``) on the synthetic store
(conftest's ``learn_store``): it reads the type of held-out sketches, saves and loads as
plain files, and refuses in one line what it cannot read (another framing, a mixed store,
too few types or drapes, a wrong image size)."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

pytest.importorskip("zarr")
pytest.importorskip("scipy")

from garment_ops.errors import GarmentError  # noqa: E402
from garment_ops.learn.classify import (  # noqa: E402
    TypeClassifier, accuracy_report, fit_classifier, read_training_sketches)


@pytest.fixture(scope="module")
def fitted(learn_store):
    train, ident = read_training_sketches(learn_store)
    return fit_classifier(train, ident), train, ident


def one_line(exc_info) -> str:
    msg = str(exc_info.value)
    assert msg and "\n" not in msg
    return msg


def test_reads_the_type_of_held_out_sketches_and_comes_back_the_same(fitted, learn_store, tmp_path):
    clf, train, ident = fitted
    assert clf.classes == ("kimono", "skirt") and ident["framing"]["rule"] == "body" and clf.identity == ident
    assert {t: s.shape[1:] for t, s in train.items()} == {"kimono": (2, 224, 224), "skirt": (2, 224, 224)}
    assert clf.meta["n_sketches"] == 2 * sum(len(s) for s in train.values())
    assert f"{clf.penalty:g}" in clf.meta["cv_accuracy"]
    test, _ = read_training_sketches(learn_store, part="test")
    r = accuracy_report(clf, test, ident)
    assert r["n"] == sum(len(s) for s in test.values()) > 0 and r["n_augmented"] == r["n"]
    assert r["accuracy"] >= 0.9 and r["accuracy_augmented"] >= 0.9, r
    assert {t: sum(row.values()) for t, row in r["confusion"].items()} == {t: len(s) for t, s in test.items()}
    d = clf.save(tmp_path / "clf")
    assert sorted(p.name for p in d.iterdir()) == ["classifier.json", "classifier.npz"]
    back = TypeClassifier.load(d)
    s = test["skirt"][:, 0]
    np.testing.assert_array_equal(back.predict_proba(s), clf.predict_proba(s))
    assert back.identity == ident and back.classes == clf.classes
    p = back.probabilities(s[0])
    assert set(p) == {"kimono", "skirt"} and abs(sum(p.values()) - 1) < 1e-9 and max(p, key=p.get) == "skirt"


def relabel(store: str, dest, types) -> str:
    """A copy of ``store`` whose ``types`` record the legacy fit framing (the sketches are
    the same pixels: only the identity, which is what readers compare, changes)."""
    import zarr

    from garment_ops.sketch.identity import LEGACY_IDENTITY

    shutil.copytree(store, dest)
    root = zarr.open_group(str(dest), mode="r+")
    for t in types:
        info = dict(root[t].attrs.get("sketches", {}))
        root[t].attrs["sketches"] = {**info, "identity": {**LEGACY_IDENTITY, "framing": {"rule": "fit", "fill": 0.85,
                                                                                         "size": 224}}}
    return str(dest)


def test_sketches_of_another_framing_are_refused_in_one_line(fitted, learn_store, tmp_path):
    clf, _, _ = fitted
    fit_store = relabel(learn_store, tmp_path / "fit.zarr", ("skirt", "kimono"))
    sketches, ident = read_training_sketches(fit_store, part="test")
    assert ident["framing"]["rule"] == "fit"
    with pytest.raises(GarmentError) as e:
        accuracy_report(clf, sketches, ident)
    msg = one_line(e)
    assert "fit framing" in msg and "body framing" in msg
    mixed = relabel(learn_store, tmp_path / "mixed.zarr", ("skirt",))
    with pytest.raises(GarmentError) as e:
        read_training_sketches(mixed)
    msg = one_line(e)
    assert "skirt sketches" in msg and "kimono sketches" in msg and "resketch" in msg


def test_what_it_cannot_learn_from_or_read_is_one_line(fitted, tmp_path):
    clf, train, ident = fitted
    with pytest.raises(GarmentError) as e:
        fit_classifier({"skirt": train["skirt"]}, ident)
    assert "at least two garment types" in one_line(e)
    with pytest.raises(GarmentError) as e:
        fit_classifier({"skirt": train["skirt"], "kimono": train["kimono"][:3]}, ident)
    assert "kimono: 3 training drape(s)" in one_line(e)
    with pytest.raises(GarmentError) as e:
        clf.predict_proba(np.full((100, 100), 255, np.uint8))
    assert "224x224" in one_line(e)
    with pytest.raises(GarmentError) as e:
        TypeClassifier.load(tmp_path / "nothing")
    assert "no type classifier at" in one_line(e)
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "classifier.json").write_text("{not json")
    (tmp_path / "bad" / "classifier.npz").write_bytes(b"")
    with pytest.raises(GarmentError) as e:
        TypeClassifier.load(tmp_path / "bad")
    assert "cannot read the type classifier" in one_line(e)
