"""Reading hd2's MCAP files as Foxglove would, with standard readers only: `mcap` for the
container, `mcap-protobuf-support` for the protobuf channels (decoded from the schema the file
embeds), and the official definitions from `foxglove-schemas-protobuf` to check that every
well-known schema *is* Foxglove's. JSON schemas are checked against what Foxglove's
JSON-schema parser accepts: one `type` string per field, no `null`, no type lists."""

import importlib
import json

from google.protobuf import descriptor_pb2
from mcap.decoder import DecoderFactory as _Base
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoders

JSON_TYPES = {"object", "array", "string", "number", "integer", "boolean"}


class JsonDecoders(_Base):
    """Decodes JSON channels (the `mcap` package ships none)."""

    def decoder_for(self, message_encoding, schema):
        return json.loads if message_encoding == "json" else None


def check_json_schema(node, where="schema"):
    """Raises AssertionError where `node` uses something Foxglove's parser rejects."""
    if isinstance(node, dict):
        if "type" in node:
            t = node["type"]
            assert isinstance(t, str) and t in JSON_TYPES, f"{where}: type {t!r} (one type string only)"
            if t == "object":
                assert isinstance(node.get("properties"), dict), f"{where}: object without properties"
            if t == "array":
                assert isinstance(node.get("items"), dict), f"{where}: array without items"
        for k, v in node.items():
            assert v is not None, f"{where}.{k} is null"
            check_json_schema(v, f"{where}.{k}")
    elif isinstance(node, list):
        for i, v in enumerate(node):
            check_json_schema(v, f"{where}[{i}]")


def check_json_message(value, schema, where="message"):
    """The message matches its schema's types (fields may be omitted, never null)."""
    t = schema.get("type")
    assert value is not None, f"{where} is null"
    if t == "object":
        assert isinstance(value, dict), where
        for k, v in value.items():
            assert k in schema["properties"], f"{where}: {k} is not in the schema"
            check_json_message(v, schema["properties"][k], f"{where}.{k}")
    elif t == "array":
        assert isinstance(value, list), where
        for i, v in enumerate(value):
            check_json_message(v, schema["items"], f"{where}[{i}]")
    elif t == "number":
        assert isinstance(value, (int, float)) and not isinstance(value, bool), where
    elif t == "integer":
        assert isinstance(value, int) and not isinstance(value, bool), where
    elif t == "string":
        assert isinstance(value, str), where


def _fields(desc):
    """(name, number, type, label, type name) of every field of a message descriptor, nested
    message types followed, so two descriptors compare structurally."""
    out, seen, todo = {}, set(), [desc]
    while todo:
        d = todo.pop()
        if d.full_name in seen:
            continue
        seen.add(d.full_name)
        out[d.full_name] = sorted(
            (f.name, f.number, f.type, f.is_repeated, f.message_type.full_name if f.message_type else
             (f.enum_type.full_name if f.enum_type else ""))
            for f in d.fields
        )
        todo.extend(f.message_type for f in d.fields if f.message_type)
        for f in d.fields:
            if f.enum_type:
                out[f.enum_type.full_name] = sorted((v.name, v.number) for v in f.enum_type.values)
    return out


def check_official(schema):
    """The embedded protobuf schema of a `foxglove.X` channel is the official `foxglove.X`."""
    from google.protobuf import descriptor_pool

    name = schema.name
    assert name.startswith("foxglove."), name
    official = importlib.import_module(f"foxglove_schemas_protobuf.{name.split('.', 1)[1]}_pb2")
    official_desc = getattr(official, name.split(".", 1)[1]).DESCRIPTOR
    fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
    pool = descriptor_pool.DescriptorPool()
    for fd in fds.file:
        pool.Add(fd)
    embedded = pool.FindMessageTypeByName(name)
    assert _fields(embedded) == _fields(official_desc), f"{name} differs from the official schema"


def read_all(path):
    """Every message of the file, decoded: a list of (topic, schema name, decoded). Checks each
    schema once (official protobuf, or Foxglove-parsable JSON) and each JSON message against
    its schema."""
    out, checked = [], {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[ProtobufDecoders(), JsonDecoders()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            if schema.id not in checked:
                if schema.encoding == "protobuf":
                    if schema.name.startswith("foxglove."):
                        check_official(schema)
                    checked[schema.id] = None
                else:
                    assert schema.encoding == "jsonschema", schema.encoding
                    s = json.loads(schema.data)
                    check_json_schema(s, schema.name)
                    checked[schema.id] = s
            if checked[schema.id] is not None:
                check_json_message(decoded, checked[schema.id], channel.topic)
            out.append((channel.topic, schema.name, decoded, message.log_time))
    return out
