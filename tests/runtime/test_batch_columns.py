"""Batched posts taken apart as columns give back every section as it was encoded, and their tags
bind every byte of a section."""

from __future__ import annotations

import os

from hypothesis import given, settings
from hypothesis import strategies as st

from mrcps.runtime.frames import (
    BATCH_TAG,
    SECTION,
    batch_key,
    candidate_array,
    check_tag,
    decode_batch_columns,
    encode_batch,
    encode_batch_array,
    section_mac,
)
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
    # the fast checks agree with the one-by-one ones: copied keyed hashes, labels decoded at once
    assert cols.tags_match([section_mac(key, prefix) for key in keys]) == [True] * len(sections)
    wrong = [section_mac(os.urandom(32), prefix) for _ in keys]
    assert cols.tags_match(wrong) == [False] * len(sections)
    assert cols.tags_match([None] * len(sections)) == [False] * len(sections)
    every = cols.all_labels()
    ascii_only = all(x.isascii() for _, _, labels in sections for x in labels)
    assert (every is not None) == ascii_only
    if every is not None:
        assert every == [cols.labels(i) for i in range(len(sections))]


@settings(max_examples=40, deadline=None)
@given(sections=st.lists(section, min_size=1, max_size=6), data=st.data())
def test_every_covered_byte_breaks_only_its_own_section(sections, data) -> None:  # type: ignore[no-untyped-def]
    """A byte changed anywhere a tag covers fails that section's fast check and no other's; the
    keyed hashes kept between frames (``macs``) are per key expression."""
    keys = [os.urandom(32) for _ in sections]
    macs: dict[tuple[bytes, bytes], object] = {}
    heads = [
        (robot, os.urandom(8).hex(), key, len(cands), "\n".join(labels))
        for (robot, cands, labels), key in zip(sections, keys, strict=True)
    ]
    every = candidate_array([Candidate(*c) for _, cands, _ in sections for c in cands], 14)
    for where in (WHERE, "mrcps/t/worker/9/post", WHERE):  # one cache, two key expressions
        frame = encode_batch_array("t", 3, 1, 14, where, heads, every, macs)
        prefix = where.encode() + b"\0"
        cols = decode_batch_columns(frame, "t", 14)
        assert cols.tags_match([section_mac(k, prefix) for k in keys]) == [True] * len(sections)
    i = data.draw(st.integers(0, len(sections) - 1))
    covered = cols.signed(i)
    j = data.draw(st.integers(0, len(covered) - 1))
    body = bytearray(cols.body)
    # where byte j of section i's covered bytes lies in the body
    size, at = cols.candidates.dtype.itemsize, 0
    parts = [
        (i * SECTION.size, SECTION.size - 16),  # its head without the tag
        (cols.cand_at + cols.start[i] * size, (cols.stop[i] - cols.start[i]) * size),
        (cols.label_bounds[i], cols.label_bounds[i + 1] - cols.label_bounds[i]),
    ]
    for begin, length in parts:
        if j < at + length:
            body[begin + j - at] ^= 1
            break
        at += length
    tampered = cols._replace(body=bytes(body))
    got = tampered.tags_match([section_mac(k, WHERE.encode() + b"\0") for k in keys])
    assert got == [n != i for n in range(len(sections))]


@settings(max_examples=40, deadline=None)
@given(sections=st.lists(section, min_size=1, max_size=6), data=st.data())
def test_the_batch_tag_needs_every_sections_key(sections, data) -> None:  # type: ignore[no-untyped-def]
    """A batch's own tag verifies only under the key made from every section's robot and session
    key in section order; any other key, order or changed byte fails it, while each section's
    own tag still tells the genuine sections from the others."""
    robots = [robot for robot, _, _ in sections]
    keys = [os.urandom(32) for _ in sections]
    frame = encode_batch(
        "t",
        7,
        1,
        14,
        WHERE,
        [
            (robot, os.urandom(8).hex(), key, [Candidate(*c) for c in cands], "\n".join(labels))
            for (robot, cands, labels), key in zip(sections, keys, strict=True)
        ],
    )
    cols = decode_batch_columns(frame, "t", 14)
    prefix = WHERE.encode() + b"\0"
    assert cols.batch_signed(batch_key(robots, keys), prefix)
    assert not cols.batch_signed(batch_key(robots, keys), b"mrcps/t/worker/2/post\0")
    i = data.draw(st.integers(0, len(sections) - 1))
    other = [*keys[:i], os.urandom(32), *keys[i + 1 :]]  # one key not the section's
    assert not cols.batch_signed(batch_key(robots, other), prefix)
    if len(set(keys)) > 1 and len(sections) > 1:
        assert not cols.batch_signed(batch_key(robots, keys[1:] + keys[:1]), prefix)
    shifted = [*robots[:i], robots[i] + 1, *robots[i + 1 :]]
    assert not cols.batch_signed(batch_key(shifted, keys), prefix)
    j = data.draw(st.integers(0, len(cols.body) - BATCH_TAG - 1))
    body = bytearray(cols.body)
    body[j] ^= 1
    assert not cols._replace(body=bytes(body)).batch_signed(batch_key(robots, keys), prefix)
    # a batch signed with one wrong section key: its own tag fails, the others' tags hold
    mixed = encode_batch(
        "t", 7, 1, 14, WHERE, [(robot, "00" * 8, key, [], "") for robot, key in zip(robots, other, strict=True)]
    )
    cols = decode_batch_columns(mixed, "t", 14)
    assert not cols.batch_signed(batch_key(robots, keys), prefix)
    macs = [section_mac(key, prefix) for key in keys]
    assert cols.tags_match(macs) == [n != i or keys[n] == other[n] for n in range(len(sections))]


def test_labels_at_the_bound_of_a_post_are_left_to_the_per_section_check() -> None:
    """A section whose labels could exceed a post's bound (65,536 labels) is never decoded
    batch-wise: the per-section check (which refuses it) decides."""
    over = encode_batch("t", 1, 1, 14, WHERE, [(1, "00" * 8, bytes(32), [], "\n" * (1 << 16))])
    cols = decode_batch_columns(over, "t", 14)
    assert cols.all_labels() is None and len(cols.labels(0)) == (1 << 16) + 1
    under = encode_batch("t", 1, 1, 14, WHERE, [(1, "00" * 8, bytes(32), [], "\n" * ((1 << 16) - 2))])
    assert decode_batch_columns(under, "t", 14).all_labels() == [("",) * ((1 << 16) - 1)]
