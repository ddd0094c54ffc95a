"""`sngnn_ros.estimator.clock`: what a jump of the node's clock does and what it reports."""

from __future__ import annotations

from sngnn_ros.estimator.clock import REPORT_S, ClockJumps
from sngnn_ros.estimator.health import OK, WARN

SEC = 10**9


def test_a_jump_ahead_settles_for_max_input_age_s_and_a_jump_back_ends_it() -> None:
    j = ClockJumps()
    assert not j.settling(0)
    ahead = j.jumped(30 * SEC, 130 * SEC, max_input_age_s=2.0, wall_s=10.0)
    assert not ahead.back and ahead.describe() == "jumped ahead by 30.00 s"
    assert j.settling(130 * SEC) and j.settling(132 * SEC - 1)
    assert not j.settling(132 * SEC)
    j.jumped(30 * SEC, 200 * SEC, max_input_age_s=0.0, wall_s=11.0)
    assert not j.settling(200 * SEC)  # no age limit: nothing goes stale, nothing to wait for
    j.jumped(30 * SEC, 300 * SEC, max_input_age_s=2.0, wall_s=12.0)
    back = j.jumped(-290 * SEC, 10 * SEC, max_input_age_s=2.0, wall_s=13.0)
    assert back.back and back.describe() == "jumped back by 4.8 min"
    assert not j.settling(10 * SEC)
    assert (j.back, j.ahead) == (1, 3)


def test_the_status_warns_for_a_while_after_a_jump_then_says_when_it_was() -> None:
    j = ClockJumps()
    st = j.status(0.0, sim_time=True)
    assert st.name == "clock" and st.level == OK and st.message == "no jumps"
    assert st.values["clock"].startswith("simulated")
    j.jumped(-12 * SEC, 100 * SEC, 2.0, wall_s=50.0)
    st = j.status(51.0, sim_time=True)
    assert st.level == WARN and "jumped back by 12.00 s (a looping bag?)" in st.message
    assert "cleared" in st.message and st.values["jumps back"] == "1"
    assert st.values["last jump"] == "jumped back by 12.00 s, to 100.000 s"
    st = j.status(50.0 + REPORT_S + 0.1, sim_time=True)
    assert st.level == OK and st.message == "steady since it jumped back by 12.00 s"
    j.jumped(60 * SEC, 160 * SEC, 2.0, wall_s=70.0)
    st = j.status(70.5, sim_time=False)
    assert st.level == WARN and "jumped ahead by 60.00 s" in st.message
    assert st.values["clock"] == "system"
