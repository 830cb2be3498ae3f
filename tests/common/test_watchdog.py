"""The watchdog: a block stuck in one long call is ended at its limit, not at the call's end."""

import threading
import time

import pytest

from lasertwin.common.watchdog import watchdog
from lasertwin.exceptions import TrialTimeout


def test_a_sleep_is_cut_at_the_limit():
    t0 = time.monotonic()
    with pytest.raises(TrialTimeout, match="0.3 s"):
        with watchdog(0.3):
            time.sleep(30)
    assert 0.25 < time.monotonic() - t0 < 5.0
    time.sleep(0.4)  # disarmed: nothing fires after the block


def test_no_limit_and_a_quick_block_do_nothing():
    with watchdog(None) as dog:
        dog.check()
    with watchdog(5.0) as dog:
        dog.check()


def test_off_the_main_thread_the_tick_check_ends_it():
    seen = []

    def work():
        try:
            with watchdog(0.2) as dog:
                while True:
                    time.sleep(0.05)
                    dog.check()
        except TrialTimeout as err:
            seen.append(err)

    thread = threading.Thread(target=work)
    thread.start()
    thread.join(10)
    assert len(seen) == 1 and seen[0].limit_s == 0.2
