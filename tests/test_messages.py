"""Error messages write numbers plainly: 0.05 and [0.05], never np.float64(0.05) or Array(0.05, dtype=float64)."""

import math

import jax.numpy as jnp
import numpy as np
import pytest

from fpvjax._text import plain_text


def test_plain_text_writes_python_numbers():
    assert plain_text([np.float64(0.05), np.float64(0.1)]) == "[0.05, 0.1]"
    assert plain_text((np.float64(5.0), np.int64(25))) == "(5.0, 25)"
    assert plain_text(np.array([0.5, 1.0])) == "[0.5, 1.0]"
    assert plain_text(jnp.asarray(0.25)) == "0.25"
    assert plain_text({"ea": np.float64(950.0)}) == "{'ea': 950.0}"
    assert plain_text("mm") == "'mm'" and plain_text(math.nan) == "nan" and plain_text(None) == "None"


def _message(call):
    with pytest.raises(ValueError) as info:
        call()
    return str(info.value)


def test_messages_with_numpy_and_jax_numbers_read_plainly(db):
    from fpvjax.analysis import channel_summary, detect_snatch
    from fpvjax.calibrate import synthesize
    from fpvjax.model import make_line
    from fpvjax.waves import RegularWave, wave_load

    t = np.linspace(0.0, 10.0, 101)
    cases = {
        # periods of 9 s and 20 s are outside the shipped database (0.2 s to 3 s model scale)
        "period(s) [9.0, 20.0] s lie outside": lambda: db.check_omega(2 * np.pi / np.array([9.0, 20.0])),
        "wave height must be a positive number, got -0.05.": lambda: wave_load(
            RegularWave(height=np.float64(-0.05), period=1.2), db),
        "ea must be positive, got 0.0.": lambda: make_line(
            segments=4, unstretched_length=1.0, ea=jnp.asarray(0.0), mass_per_length=0.1, weight_per_length=0.5,
            diameter=0.004),
        "noise_frac must be a finite number >= 0, got nan.": lambda: synthesize("WR3", noise_frac=np.float64(np.nan)),
        "no finite samples in the window (5.0, 6.0).": lambda: channel_summary(
            t, np.full_like(t, np.nan), window=(np.float64(5.0), np.float64(6.0))),
        "static tension must be positive, got [-1.0].": lambda: detect_snatch(
            t, np.ones_like(t), static_tension=np.array([-1.0])),
    }
    for expected, call in cases.items():
        text = _message(call)
        assert expected in text, text
        assert "np." not in text and "Array(" not in text and "dtype" not in text, text
