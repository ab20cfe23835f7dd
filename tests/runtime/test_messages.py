"""The wire format: round trips, zero copy, and every way a peer can get the frames wrong."""
import msgpack
import numpy as np
import pytest

from kagami.runtime.errors import MessageError
from kagami.runtime.messages import Message, decode, encode, summarise
from kagami.runtime.schemas import validate_message


def _msg(body, topic="ticks"):
    return Message(topic=topic, schema="tick", version=1, seq=7, stamp_ns=123, trace=[["t", 1, 2]], body=body)


def test_round_trip_keeps_envelope_and_arrays():
    image = np.random.default_rng(0).integers(0, 255, (48, 64, 3), dtype=np.uint8)
    frames = encode(_msg({"n": 7, "payload": image, "nested": {"pts": np.eye(3)}}))
    msg = decode(frames)
    assert (msg.topic, msg.schema, msg.version, msg.seq, msg.stamp_ns) == ("ticks", "tick", 1, 7, 123)
    assert msg.trace == [["t", 1, 2]]
    np.testing.assert_array_equal(msg.body["payload"], image)
    np.testing.assert_array_equal(msg.body["nested"]["pts"], np.eye(3))
    assert msg.wire["payload"] == {"__ndarray__": 0, "dtype": "|u1", "shape": [48, 64, 3], "encoding": "raw"}


def test_arrays_travel_uncopied_both_ways():
    image = np.zeros((480, 640, 3), np.uint8)
    frames = encode(_msg({"n": 1, "payload": image}))
    assert frames[2] is image  # the array itself is the frame: no copy on send
    received = decode(frames).body["payload"]
    assert np.shares_memory(received, image)  # viewed in place on receive
    assert not received.flags.writeable


def test_non_contiguous_arrays_are_made_contiguous():
    a = np.arange(24, dtype=np.int32).reshape(4, 6)[:, ::2]
    np.testing.assert_array_equal(decode(encode(_msg({"a": a}))).body["a"], a)


@pytest.mark.parametrize("frames, fragment", [
    ([b"ticks"], "at least 2 frames"),
    ([b"ticks", b"\xc1\xff\x00garbage"], "not valid msgpack"),
    ([b"ticks", msgpack.packb([1, 2, 3])], "not a map"),
    ([b"ticks", msgpack.packb({"seq": 1, "stamp_ns": 1, "trace": []})], "missing envelope"),
    ([b"ticks", msgpack.packb({"schema": "tick", "seq": 1, "stamp_ns": 1, "trace": []})], "'schema' must be"),
    ([b"ticks", msgpack.packb({"schema": {"name": "t", "version": 1}, "seq": -1, "stamp_ns": 1, "trace": []})], "seq"),
    ([b"ticks", msgpack.packb({"schema": {"name": "t", "version": 1}, "seq": 1, "stamp_ns": 1,
                               "trace": [1]})], "trace"),
    ([b"\xff\xfe", msgpack.packb({})], "UTF-8"),
])
def test_malformed_frames_raise_message_error(frames, fragment):
    with pytest.raises(MessageError, match=fragment):
        decode(frames)


def test_buffer_of_the_wrong_size_is_refused():
    frames = encode(_msg({"payload": np.zeros((10, 10), np.float32)}))
    frames[2] = b"\x00" * 399
    with pytest.raises(MessageError, match="holds 399 bytes"):
        decode(frames)


def test_missing_buffer_extra_buffer_and_bad_dtype_are_refused():
    frames = encode(_msg({"payload": np.zeros(4, np.uint8)}))
    with pytest.raises(MessageError, match="buffers came"):
        decode(frames[:2])
    with pytest.raises(MessageError, match="described by no array"):
        decode([*frames, b"extra"])
    wire = msgpack.unpackb(frames[1])
    wire["payload"]["dtype"] = "O"
    with pytest.raises(MessageError, match="dtype"):
        decode([frames[0], msgpack.packb(wire), frames[2]])


@pytest.mark.parametrize("change, fragment", [
    ({"shape": [2 ** 32, 2 ** 32]}, "needs"),            # a size that overflows int64
    ({"shape": [True]}, "bad shape"),                    # bools are not dimensions
    ({"dtype": None}, "names no dtype"),
    ({"dtype": "not-a-dtype"}, "unknown dtype"),
    ({"encoding": "jpeg"}, "jpeg buffer does not decode"),
    ({"__ndarray__": True}, "points at buffer"),
])
def test_hostile_array_descriptors_are_malformed_not_crashes(change, fragment):
    frames = encode(_msg({"payload": np.zeros(4, np.uint8)}))
    wire = msgpack.unpackb(frames[1])
    wire["payload"].update(change)
    with pytest.raises(MessageError, match=fragment):
        decode([frames[0], msgpack.packb(wire), b""])


def test_bool_seq_and_non_string_keys_are_refused():
    wire = msgpack.unpackb(encode(_msg({"n": 1}))[1])
    wire["seq"] = True
    with pytest.raises(MessageError, match="seq"):
        decode([b"ticks", msgpack.packb(wire)])
    with pytest.raises(MessageError, match="map keys must be strings"):
        encode(_msg({"points": {3: [1, 2]}}))


def test_numpy_scalars_tuples_and_arrays_deep_in_lists_round_trip():
    body = {"n": np.int64(3), "f": np.float32(0.5), "ok": np.bool_(True), "pair": (1, 2.5),
            "parts": [{"pose": np.eye(2)}, {"name": "lid", "size": [0.1, 0.2]}]}
    back = decode(encode(_msg(body))).body
    assert (back["n"], back["f"], back["ok"], back["pair"]) == (3, 0.5, True, [1, 2.5])
    assert type(back["n"]) is int and type(back["ok"]) is bool
    np.testing.assert_array_equal(back["parts"][0]["pose"], np.eye(2))
    assert back["parts"][1] == {"name": "lid", "size": [0.1, 0.2]}


def test_a_non_string_key_anywhere_is_refused_by_the_sender():
    with pytest.raises(MessageError, match=r"map keys must be strings.*\[7\]"):
        encode(_msg({"objects": [{"parts": [{"size": [1, 2]}, {7: "x"}]}]}))


def test_a_body_that_contains_itself_is_refused_not_looped_over():
    body = {"parts": []}
    body["parts"].append(body)
    with pytest.raises(MessageError, match="cannot carry"):
        encode(_msg(body))


def test_object_arrays_and_unpackable_values_cannot_be_sent():
    with pytest.raises(MessageError):
        encode(_msg({"a": np.array([object()])}))
    with pytest.raises(MessageError):
        encode(_msg({"a": {1, 2}}))
    with pytest.raises(MessageError, match="reserved"):
        encode(_msg({"seq": 3}))


def test_real_messages_match_their_schema_and_violations_are_named():
    good = decode(encode(_msg({"n": 3, "payload": np.zeros(3, np.uint8)})))
    assert validate_message(good.wire) == []
    bad = decode(encode(_msg({"n": "three", "payload": np.zeros(3, np.uint8)})))
    problems = validate_message(bad.wire)
    assert problems and problems[0].startswith("n:")


def test_summarise_shows_arrays_by_shape_and_dtype():
    s = summarise({"image": np.zeros((480, 640, 3), np.uint8), "p": np.array([1.0, 2.0])})
    assert s == {"image": "<uint8 (480, 640, 3)>", "p": [1.0, 2.0]}
