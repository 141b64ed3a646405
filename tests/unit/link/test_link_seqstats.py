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
