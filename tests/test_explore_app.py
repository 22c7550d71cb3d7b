"""The Panel layer without a browser: widgets come from the registry, a slider release reaches the
state, errors become a line in the page. (The browser tests drive the same page for real.)"""

import importlib.util

import pytest

# The extra is checked without importing it: panel takes ~1.4 s to import, and every test worker
# collects this module; the app imports it on first use.
if importlib.util.find_spec("panel") is None:
    pytest.skip("needs the optional explore extra (panel)", allow_module_level=True)

from omegaturn.explore.app import ExplorerApp  # noqa: E402
from omegaturn.explore.state import ExplorerInputs, format_turning  # noqa: E402
from omegaturn.gaits import get_template  # noqa: E402


def release(w, value):
    """What the browser's slider release sets (``value_throttled`` is read-only from Python)."""
    import param
    w.value = value
    with param.edit_constant(w):
        w.value_throttled = value


def test_sliders_are_the_templates_keys_and_a_release_recomputes():
    app = ExplorerApp()
    assert list(app.sliders) == list(get_template("two-wave").file_keys())
    w = app.sliders["A_o_deg"]
    assert (w.start, w.end) == (0.0, 180.0)  # the registry's range, in degrees
    release(w, 40.0)
    snap = app.state.snapshot
    assert app.state.inputs.param_dict["A_o_deg"] == 40.0
    assert format_turning(snap.metrics["rotation_deg_per_cycle"]) in app.numbers.object


def test_template_switch_rebuilds_the_sliders():
    app = ExplorerApp()
    app.template.value = "serpenoid"
    assert list(app.sliders) == list(get_template("serpenoid").file_keys())
    assert app.state.inputs.template == "serpenoid" and app.state.snapshot.ok


def test_infeasible_and_bad_values_are_messages():
    app = ExplorerApp()
    release(app.sliders["A_o_deg"], 60.0)
    assert "infeasible" in app.message.object and "ot-warning" in app.message.object
    release(app.robot_sliders["link_width_m"], 0.3)  # wider than the link
    assert "link_width_m" in app.message.object and "ot-error" in app.message.object
    assert "—" in app.numbers.object


def test_bad_upload_is_a_notice_and_changes_nothing():
    app = ExplorerApp()
    before = app.state.inputs
    app.upload.filename = "x.json"
    app.upload.value = b"{oops"
    assert "could not load" in app.notice.object and app.state.inputs == before


def test_optimize_refuses_other_templates_with_a_line():
    app = ExplorerApp(ExplorerInputs.example("offset"))
    app.optimize()  # the button's action
    assert "two-wave" in app.notice.object


def test_callback_exception_is_one_line_and_no_raise(capsys):
    app = ExplorerApp()

    def boom(_):
        raise RuntimeError("kaput\nsecond line")
    app.guarded(boom)(None)  # the guard every callback runs under
    assert "internal error: RuntimeError: kaput" in app.notice.object and "second line" not in app.notice.object
    assert "Traceback" in capsys.readouterr().err  # for the server's log, not the page


def test_mujoco_animation_is_dropped_when_the_gait_changes():
    pytest.importorskip("mujoco")
    import time
    app = ExplorerApp()
    app.run_mujoco()  # the button's action
    t0 = time.time()
    while app.jobs_running and time.time() - t0 < 120:
        app.poll_jobs()  # as the page's timer does
        time.sleep(0.1)
    assert "status ok" in app.job_text.object and app.anim_select.value == "MuJoCo"
    release(app.sliders["A_o_deg"], 41.0)
    assert app.anim_select.value == "quasi-static" and app.anim_select.disabled


def test_per_link_preset_turns_the_link_sliders_off_and_custom_back_on():
    app = ExplorerApp()
    rp = app.robot_panel
    assert rp.select.value == "uniform-9x14" and not app.robot_sliders["link_length_m"].disabled
    rp.select.value = "paper-16"  # the user's choice in the selector
    assert app.state.robot_label == "paper-16"
    assert all(w.disabled for w in app.robot_sliders.values()) and app.sliders["joints"].disabled
    # the sliders show the robot's scalars: mean link length, smallest limit
    assert app.robot_sliders["link_length_m"].value == pytest.approx(1.12 / 9)
    assert app.robot_sliders["theta_max_deg"].value == pytest.approx(90.0)
    assert 'id="ot-robot"' in rp.info.object and "0.07, 0.14 x7, 0.07 m" in rp.info.object
    assert format_turning(app.state.snapshot.metrics["rotation_deg_per_cycle"]) in app.numbers.object
    app.template.value = "serpenoid"  # a new joints slider is off too
    assert app.sliders["joints"].disabled
    rp.select.value = "custom (sliders)"
    assert not any(w.disabled for w in app.robot_sliders.values()) and not app.sliders["joints"].disabled
    release(app.robot_sliders["link_length_m"], 0.2)
    assert app.state.robot.lengths.tolist() == [0.2] * 9 and rp.select.value == "custom (sliders)"


def test_robot_file_upload_and_a_bad_one():
    app = ExplorerApp()
    rp = app.robot_panel
    rp.upload.filename = "bad.urdf"
    rp.upload.value = b"<robot/>"
    assert "could not load robot" in app.notice.object and "ot-error" in app.notice.object
    assert app.state.robot_label == "uniform-9x14"
    rp.upload.filename = "six.json"
    rp.upload.value = b'{"joints": 6, "link_lengths_m": [0.1, 0.2, 0.1, 0.2, 0.1, 0.2, 0.1]}'
    assert "loaded robot" in app.notice.object and rp.select.value == "file 'six.json'"
    assert app.sliders["joints"].value == 6 and app.sliders["joints"].disabled
    assert "file 'six.json'" in rp.select.options


def test_panel_still_debounces_by_this_attribute():
    """The sliders set Panel's private ``Syncable._debounce`` to 0 (no public setting removes the
    50 ms server-side wait, see explore/widgets.py); this fails when Panel drops or stops reading it."""
    import inspect

    from panel.reactive import Syncable

    from omegaturn.explore.widgets import _slider_classes
    assert isinstance(Syncable._debounce, int) and Syncable._debounce > 0
    assert "self._debounce" in inspect.getsource(Syncable._server_change)
    float_slider, int_slider = _slider_classes()
    import panel as pn
    assert issubclass(float_slider, pn.widgets.FloatSlider) and issubclass(int_slider, pn.widgets.IntSlider)
    assert float_slider._debounce == 0 and int_slider._debounce == 0
    app = ExplorerApp()
    assert all(w._debounce == 0 for w in list(app.sliders.values()) + list(app.robot_sliders.values()))
