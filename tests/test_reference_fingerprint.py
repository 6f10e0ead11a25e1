import numpy as np
import pytest

from pushstep.learn.reference_fingerprint import bitwise_digest, reference_change_note, reference_fingerprint


def windows(seed=0):
    return np.random.default_rng(seed).normal(size=(300, 5, 40)).astype(np.float32)


def rounded_elsewhere(w, seed=1):
    """The same windows as another CPU's kernels round them: about half the values one float32 ulp off."""
    flip = np.random.default_rng(seed).integers(-1, 2, size=w.shape)
    return np.where(flip > 0, np.nextafter(w, np.float32(np.inf)),
                    np.where(flip < 0, np.nextafter(w, np.float32(-np.inf)), w)).astype(np.float32)


def state_of(w):
    return {"reference_digest": bitwise_digest(w), "reference_fingerprint": reference_fingerprint(w)}


def test_another_cpus_rounding_is_not_a_change_of_motions():
    w = windows()
    other = rounded_elsewhere(w)
    assert bitwise_digest(other) != bitwise_digest(w)
    assert reference_change_note(state_of(w), other, "clips") is None


def test_a_changed_clip_is_reported():
    w = windows()
    changed = w.copy()
    changed[:3, :, 7] += 0.05  # one short clip's windows: one feature moves by 5 cm
    note = reference_change_note(state_of(w), changed, "110 clips")
    assert note is not None and "changed" in note and "110 clips" in note


def test_more_or_fewer_windows_are_reported():
    w = windows()
    assert reference_change_note(state_of(w), w[:-1], "clips") is not None


def test_a_checkpoint_with_only_a_digest_says_what_the_mismatch_may_mean():
    w = windows()
    old = {"reference_digest": bitwise_digest(w)}
    assert reference_change_note(old, w, "clips") is None
    note = reference_change_note(old, rounded_elsewhere(w), "clips")
    assert note is not None and "rounds" in note


def test_windows_of_the_wrong_shape_are_refused():
    with pytest.raises(ValueError, match="windows"):
        reference_fingerprint(np.zeros((3, 40)))
