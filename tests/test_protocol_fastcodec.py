"""The generated per-message codec (protocol/fastcodec.py) against the reference interpreter
(Codec.decode_reference / encode_reference): the same messages, bytes and errors for valid,
truncated, mutated and random payloads and for messages holding values of any type; and
valid input is really taken by the generated functions, not by the fallback."""

from __future__ import annotations

import math
import struct
import threading

import pytest
from aharobot.protocol import Codec, ProtocolError, default_codec, fastcodec
from aharobot.protocol.codec import GENERATE_AFTER_USES
from hypothesis import given, settings
from hypothesis import strategies as st
from test_protocol_hypothesis import CI, MESSAGE_NAMES, _mutated_payloads, any_message, messages

CODEC = default_codec()


def _outcome(action) -> tuple:
    """What a decode or encode gave: the result (typed, via repr) or the error."""
    try:
        result = action()
    except ProtocolError as exc:
        return ("error", int(exc.code), exc.field, exc.index)
    except (TypeError, ValueError, OverflowError, struct.error) as exc:
        # struct.error: the reference lets 0.0 pass as a bool and then cannot pack it
        return ("raised", type(exc).__name__)
    return ("ok", repr(result), result)


def _decode_both(msg_id: int, payload: bytes) -> tuple[tuple, tuple]:
    fast = _outcome(lambda: CODEC.decode_payload(msg_id, payload))
    reference = _outcome(lambda: CODEC.decode_reference(msg_id, payload))
    return fast, reference


@pytest.mark.parametrize("name", MESSAGE_NAMES)
@CI
@given(data=st.data())
def test_generated_functions_take_every_valid_message(name, data):
    message = data.draw(messages(name))
    spec = CODEC.schema.messages[name]
    payload = fastcodec.build_encoder(CODEC, spec)(message)  # raises Fallback if not taken
    assert payload == CODEC.encode_reference(message)
    decoded = fastcodec.build_decoder(CODEC, spec)(payload)
    reference = CODEC.decode_reference(message.ID, payload)
    assert repr(decoded) == repr(reference) and decoded == reference


@settings(CI, max_examples=300)
@given(message=any_message)
def test_every_prefix_of_a_payload_decodes_like_the_reference(message):
    """Short payloads: bad_length at the same field, or defaults for appended fields."""
    payload = CODEC.encode_reference(message)
    for end in range(len(payload) + 1):
        fast, reference = _decode_both(message.ID, payload[:end])
        assert fast == reference, end


@settings(CI, max_examples=1500)
@given(case=_mutated_payloads())
def test_mutated_payloads_decode_like_the_reference(case):
    fast, reference = _decode_both(*case)
    assert fast == reference


@settings(CI, max_examples=600)
@given(msg_id=st.integers(0, 255), payload=st.binary(max_size=80))
def test_random_payloads_decode_like_the_reference(msg_id, payload):
    fast, reference = _decode_both(msg_id, payload)
    assert fast == reference


ODD_VALUES = st.one_of(
    st.integers(-(2**33), 2**33),
    st.sampled_from([0, 1, -1, 255, 256, 65535, 65536, 1000, 1001, -1001, 4095, 4096]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, 1.0, -0.0, math.nan, math.inf, 1e39, 3.4028235e38, 16.0, 16.000001]),
    st.booleans(),
    st.none(),
    st.text(max_size=30),
    st.sampled_from(["", "a\x7f", "é", "x" * 16, "x" * 17, "x" * 24, "x" * 25]),
    st.sampled_from([member for enum in CODEC.enums.values() for member in enum]),
    st.lists(st.integers(0, 3), max_size=3),
)


@settings(CI, max_examples=1500)
@given(message=any_message, data=st.data())
def test_messages_holding_odd_values_encode_like_the_reference(message, data):
    """Replace one field (of the message or of one of its records) by a value of any type."""
    fields = message.SPEC.fields
    if not fields:
        return
    owner = message
    f = data.draw(st.sampled_from(fields))
    items = getattr(message, f.name)
    if f.kind == "array" and items and data.draw(st.booleans()):
        owner = data.draw(st.sampled_from(items))
        f = data.draw(st.sampled_from(f.record.fields))
    setattr(owner, f.name, data.draw(ODD_VALUES))
    fast = _outcome(lambda: CODEC.encode_payload(message))
    reference = _outcome(lambda: CODEC.encode_reference(message))
    assert fast == reference


def test_classes_are_made_on_first_use_and_once_across_threads():
    codec = Codec(CODEC.schema)
    ping = codec.messages["ping"](token=7)
    assert codec.decode_payload(ping.ID, codec.encode_payload(ping)) == ping
    assert set(codec.messages._made) == {"ping"}  # type: ignore[attr-defined]
    barrier = threading.Barrier(8)
    seen: list[type] = []

    def first_use() -> None:
        barrier.wait()
        seen.append(codec.messages["telemetry"])

    threads = [threading.Thread(target=first_use) for _ in range(8)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert len(set(seen)) == 1 and seen[0] is codec.by_id[seen[0].ID]


def test_the_functions_of_a_message_are_generated_after_a_few_uses():
    codec = Codec(CODEC.schema)
    ping = codec.messages["ping"](token=7)
    payload = codec.encode_reference(ping)
    for _ in range(GENERATE_AFTER_USES - 1):  # a one-shot command: interpreted
        assert codec.encode_payload(ping) == payload
        assert codec.decode_payload(ping.ID, payload) == ping
    assert not codec._decoders and not codec._encoders
    assert codec.encode_payload(ping) == payload
    assert codec.decode_payload(ping.ID, payload) == ping
    assert set(codec._decoders) == set(codec._encoders) == {ping.ID}
