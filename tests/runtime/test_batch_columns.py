"""Batched posts taken apart as columns give back every section as it was encoded, and their tags
bind every byte of a section."""

from __future__ import annotations

import os

from hypothesis import given, settings
from hypothesis import strategies as st

from mrcps.runtime.frames import check_tag, decode_batch_columns, encode_batch
from mrcps.selection import Candidate

WHERE = "mrcps/t/worker/1/post"
label = st.text(st.characters(blacklist_characters="\n", blacklist_categories=("Cs",)), min_size=1, max_size=8)
section = st.tuples(
    st.integers(1, 2**16),
    st.lists(
        st.tuples(st.integers(0, 2**14 - 1), st.integers(-5, 5), st.floats(0, 10), st.integers(0, 2**40)), max_size=5
    ),
    st.lists(label, max_size=4),
)


@settings(max_examples=60, deadline=None)
@given(sections=st.lists(section, max_size=8), step=st.integers(0, 2**40))
def test_columns_give_back_the_sections(sections, step) -> None:  # type: ignore[no-untyped-def]
    keys = [os.urandom(32) for _ in sections]
    nonces = [os.urandom(8).hex() for _ in sections]
    frame = encode_batch(
        "t",
        step,
        1,
        14,
        WHERE,
        [
            (robot, nonce, key, [Candidate(*c) for c in cands], "\n".join(labels))
            for (robot, cands, labels), key, nonce in zip(sections, keys, nonces, strict=True)
        ],
    )
    cols = decode_batch_columns(frame, "t", 14)
    assert cols.robot.tolist() == [s[0] for s in sections]
    assert [f"{n:016x}" for n in cols.nonce.tolist()] == nonces
    assert (cols.section_step == step).all()
    prefix = WHERE.encode() + b"\0"
    for i, ((_, cands, labels), key) in enumerate(zip(sections, keys, strict=True)):
        got = cols.candidates[cols.start[i] : cols.stop[i]]
        assert got["m"][:, 0].tolist() == [c[0] for c in cands]
        assert got["o"].tolist() == [c[3] for c in cands]
        assert cols.labels(i) == tuple(labels)
        assert check_tag(key, prefix, cols.signed(i), cols.tag[i])
        assert not check_tag(os.urandom(32), prefix, cols.signed(i), cols.tag[i])
        flipped = bytearray(cols.signed(i))
        flipped[-1] ^= 1
        assert not check_tag(key, prefix, bytes(flipped), cols.tag[i])
