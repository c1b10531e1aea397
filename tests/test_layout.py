"""Named kernel layouts: pack/unpack, every kernel vector has its layout's length, every
registered controller kind dispatches."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from heli3dof.controllers import CONTROLLERS, adaptive, adaptive_lab, lqr, make_controller, pid, smc
from heli3dof.controllers.base import has_kernel
from heli3dof.controllers.dispatch import check_kind, controller_step
from heli3dof.controllers.kinds import Kind
from heli3dof.layout import Layout
from heli3dof.model import disturbances, extensions, params, sensors
from heli3dof.scenario import PRESETS
from heli3dof.sim import kernels
from heli3dof.sim.engine import Limits

STATE_LAYOUTS = {
    adaptive.AdaptiveController: (adaptive.PARAMS, adaptive.STATE),
    pid.PIDController: (pid.PARAMS, pid.STATE),
    smc.SMCController: (smc.PARAMS, smc.STATE),
    lqr.LQRController: (lqr.PARAMS, lqr.STATE),
    adaptive_lab.AdaptiveLabController: (adaptive_lab.PARAMS, adaptive_lab.STATE),
}


def test_pack_places_every_field_at_its_offset_and_unpack_reads_it_back():
    inner = Layout("inner", ("a", 1), ("b", 2))
    outer = Layout("outer", inner, ("c", 3))
    assert outer.names == ["a", "b", "c"] and outer.size == 6
    assert (outer.at("a"), outer.at("b"), outer.at("c")) == (0, 1, 3)
    v = outer.pack(c=[4, 5, 6], a=1, b=(2, 3))
    np.testing.assert_array_equal(v, [1, 2, 3, 4, 5, 6])
    back = outer.unpack(v)
    assert back["a"] == 1.0 and list(back["b"]) == [2, 3] and list(back["c"]) == [4, 5, 6]


@pytest.mark.parametrize(
    "kwargs, match",
    [({"a": 1}, r"missing \['b'\]"), ({"a": 1, "b": (1, 2), "z": 0}, r"unknown \['z'\]"),
     ({"a": 1, "b": (1, 2, 3)}, "b needs 2 values, got 3")],
)  # fmt: skip
def test_pack_refuses_missing_unknown_and_missized_fields(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Layout("l", ("a", 1), ("b", 2)).pack(**kwargs)


def test_layouts_refuse_repeated_fields_and_wrong_lengths():
    with pytest.raises(ValueError, match="repeats"):
        Layout("l", ("a", 1), ("a", 2))
    with pytest.raises(ValueError, match="is 2 long"):
        Layout("l", ("a", 2)).unpack(np.zeros(3))
    with pytest.raises(KeyError, match="no field 'q'"):
        Layout("l", ("a", 2)).at("q")


#: The registry's controllers with a compiled kernel (the plain-Python ones have no layouts).
COMPILED = sorted(n for n in CONTROLLERS if has_kernel(make_controller(n)))


@pytest.mark.parametrize("name", COMPILED)
def test_every_registered_controller_has_its_layouts_and_dispatches(name):
    c = make_controller(name)
    params_layout, state_layout = STATE_LAYOUTS[type(c)]
    kind, cp, cs = c.kernel(0.01)
    assert cp.shape == (params_layout.size,) and cs.shape == (state_layout.size,)
    assert check_kind(kind) == int(c.kind)
    sig = np.zeros(len(c.signal_names))
    y, r = np.array([0.01, 0.02, 0.0, 0.0, 0.0, 0.0]), np.zeros(6)
    u = controller_step(check_kind(kind), cp, cs, y, r, sig)
    assert np.all(np.isfinite(u)) and u != (0.0, 0.0)


def test_every_kind_has_a_registered_controller():
    assert {make_controller(n).kind for n in COMPILED} == set(Kind)


def test_a_kind_without_a_compiled_step_is_refused():
    with pytest.raises(ValueError, match="no compiled step for controller kind 99"):
        check_kind(99)


def test_model_vectors_have_their_layouts_lengths():
    lab = PRESETS["realistic"]
    assert params.HeliParams().vector().shape == (params.VECTOR.size,)
    assert lab.extensions.vector().shape == (extensions.VECTOR.size,)
    assert lab.sensors.vector(0.01).shape == (sensors.VECTOR.size,)
    assert Limits().vector(0.01).shape == (kernels.LIMITS.size,)
    jumps, torques, offsets = PRESETS["disturbances"].disturbances.encode(0.01)
    assert jumps.shape == (3, disturbances.JUMP.size)
    assert torques.shape == (0, disturbances.WINDOW.size) == offsets.shape
    # Named fields read back what was set, e.g. the rotor lag and the roll stops.
    ext = extensions.VECTOR.unpack(lab.extensions.vector())
    assert ext["rotor_lag"] == lab.extensions.rotor_lag
    np.testing.assert_array_equal(ext["roll_stops"], (1.0, *lab.extensions.roll_stops))
    sens = sensors.VECTOR.unpack(lab.sensors.vector(0.01))
    assert sens["delay"] == lab.sensors.delay
    np.testing.assert_allclose(sens["quantum"], lab.sensors.quanta())


def test_controller_layouts_name_the_gains_where_the_kernel_reads_them():
    c = dataclasses.replace(make_controller("adaptive"), eta=(1.0, 2.0, 3.0), gamma=(4, 5, 6, 7))
    fields = adaptive.PARAMS.unpack(c.kernel(0.01)[1])
    assert list(fields["eta"]) == [1, 2, 3] and list(fields["gamma"]) == [4, 5, 6, 7]
    assert fields["dt"] == 0.01 and fields["limit"] == 20.0
    state = adaptive.STATE.unpack(c.kernel(0.01)[2])
    assert list(state["p_hat"]) == list(c.p_hat0)


def test_row_names_name_every_row_and_refuse_a_miscount():
    rows = Layout("rows", ("v1", 1), ("s", 3), ("sat", 1))
    assert rows.row_names(s=("s_a", "s_b", "s_c")) == ("v1", "s_a", "s_b", "s_c", "sat")
    with pytest.raises(ValueError, match="s has 3 rows"):
        rows.row_names(s=("s_a", "s_b"))
    with pytest.raises(ValueError, match="s has 3 rows"):
        rows.row_names()  # a field of several rows needs its names
    with pytest.raises(ValueError, match=r"no field\(s\) \['x'\]"):
        rows.row_names(s=("a", "b", "c"), x=("y",))
    with pytest.raises(ValueError, match="repeats a row name"):
        rows.row_names(s=("v1", "b", "c"))


#: The kernels whose signal rows are a Layout (adaptive's law returns them as a tuple).
SIGNAL_LAYOUTS = {pid.PIDController: pid, smc.SMCController: smc, lqr.LQRController: lqr,
                  adaptive_lab.AdaptiveLabController: adaptive_lab}  # fmt: skip


@pytest.mark.parametrize("name", COMPILED)
def test_every_signal_row_is_written_under_its_layouts_name(name):
    c = make_controller(name)
    module = SIGNAL_LAYOUTS.get(type(c))
    if module is not None:
        assert c.signal_names == module.SIGNALS
        assert module.SIGNAL_ROWS.size == len(module.SIGNALS)
    kind, cp, cs = c.kernel(0.01)
    sig = np.full(len(c.signal_names), np.nan)
    y, r = np.array([0.01, 0.02, 0.0, 0.0, 0.0, 0.0]), np.zeros(6)
    controller_step(check_kind(kind), cp, cs, y, r, sig)
    assert np.all(np.isfinite(sig)), dict(zip(c.signal_names, sig, strict=True))
    named = dict(zip(c.signal_names, sig, strict=True))
    assert named["saturated"] in (0.0, 1.0)
