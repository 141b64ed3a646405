import pytest

from ddpi_mav.link.seqstats import SequenceTracker


def _feed(seqs, sender=(1, 1)):
    tr = SequenceTracker()
    kept = [s for s in seqs if tr.update(*sender, s)]
    return tr.senders[sender], kept


def test_in_order_with_wrap_has_no_loss():
    st, kept = _feed([i % 256 for i in range(1000)])
    assert (st.received, st.lost, st.duplicates, st.reordered) == (1000, 0, 0, 0)
    assert len(kept) == 1000


def test_gaps_count_lost_frames():
    seqs = [i % 256 for i in range(600) if i % 10 != 3]
    st, _ = _feed(seqs)
    assert st.lost == 60 and st.received == 540
    assert abs(st.loss_ratio - 0.1) < 1e-12


def test_duplicates_dropped_and_counted():
    seqs = []
    for i in range(300):
        seqs.append(i % 256)
        if i % 7 == 0:
            seqs.append(i % 256)
    st, kept = _feed(seqs)
    assert st.duplicates == 43 and st.lost == 0 and len(kept) == 300


def test_reorder_is_not_loss():
    seqs = list(range(10))
    seqs[4], seqs[5] = seqs[5], seqs[4]
    st, kept = _feed(seqs)
    assert (st.lost, st.reordered, st.duplicates) == (0, 1, 0) and len(kept) == 10


def test_senders_are_independent():
    tr = SequenceTracker()
    for i in range(10):
        tr.update(1, 1, i)
        tr.update(2, 1, 2 * i)
    assert tr.senders[(1, 1)].lost == 0 and tr.senders[(2, 1)].lost == 9
    assert tr.totals().received == 20


def _stream(seqs, dt=0.004, sender=(1, 1), t0=0.0, gap_at=None, gap_s=0.0, tracker=None):
    """Feed (seq, distinct content) pairs with arrival times; a silent gap of ``gap_s`` before index ``gap_at``."""
    tr = tracker or SequenceTracker()
    kept, t = [], t0
    for i, s in enumerate(seqs):
        if i == gap_at:
            t += gap_s
        t += dt
        if tr.update(*sender, s, t_s=t, key=(s, i)):
            kept.append(i)
    return tr, kept


@pytest.mark.parametrize("burst", [127, 160, 200, 254])
def test_outage_of_127_to_254_frames_drops_no_genuine_frame_and_counts_the_loss(burst):
    n_before, n_after = 300, 300
    frames = list(range(n_before)) + list(range(n_before + burst, n_before + burst + n_after))
    seqs = [f % 256 for f in frames]
    tr, kept = _stream(seqs, gap_at=n_before, gap_s=burst * 0.004)
    st = tr.senders[(1, 1)]
    assert len(kept) == len(frames)                    # a genuine frame is never dropped
    assert st.duplicates == 0 and st.lost == burst
    assert st.received == len(frames)


def test_outage_longer_than_a_sequence_cycle_counts_the_wraps_from_arrival_time():
    frames = list(range(200)) + list(range(200 + 600, 200 + 600 + 200))   # 600 frames lost: 2 wraps + 88
    tr, kept = _stream([f % 256 for f in frames], gap_at=200, gap_s=600 * 0.004)
    st = tr.senders[(1, 1)]
    assert len(kept) == 400 and st.lost == 600


def test_exact_resend_is_a_duplicate_even_after_a_gap():
    tr = SequenceTracker()
    assert tr.update(1, 1, 10, t_s=0.0, key=b"a")
    assert not tr.update(1, 1, 10, t_s=0.001, key=b"a")      # the same bytes again
    assert tr.update(1, 1, 10, t_s=0.002, key=b"b")          # same number, other content: a genuine frame
    st = tr.senders[(1, 1)]
    assert st.duplicates == 1 and st.received == 2

