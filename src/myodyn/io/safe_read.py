"""Reading files a hostile or careless user may hand us: one place for each concern, shared by all readers.

* **size**: every file is read through :func:`read_bytes`, at most ``limit`` bytes (the constants
  below); a larger file (or a device that never ends) is an error naming the size and the limit,
  raised before the file is parsed;
* **encoding**: :func:`decode` reads UTF-8 (a UTF-8 byte-order mark is dropped) and UTF-16/UTF-32
  *with* a byte-order mark; anything else (Latin-1, cp1252, UTF-16 without a mark) is refused with
  the line and the byte, not guessed: Latin-1 decodes any bytes at all, so a wrong guess could not
  be told from a right one and would change names silently;
* **YAML** (:func:`load_yaml`): PyYAML's safe loader (no Python objects), plus: a key repeated in
  one mapping is an error naming the line and the key (PyYAML keeps the last one silently: a
  second ``flexor:`` drops the first muscle); aliases are bounded by the size of the document they
  expand to (``MAX_YAML_NODES``: an alias bomb of 10^9 nodes fails at once, before anything walks
  it), a recursive alias and nesting deeper than ``MAX_YAML_DEPTH`` are errors (PyYAML's composer
  recurses: 10^5 nested brackets are a RecursionError);
* **XML** (:func:`parse_xml`): expat, with any ``<!DOCTYPE`` refused. No file myodyn reads
  (.osim, ControlSet, tool setups) has a document type; refusing the declaration itself stops
  internal entities (billion laughs), external entities (``SYSTEM "file:///etc/passwd"``) and
  parameter entities before expat reads a single one, with no extra dependency (defusedxml does
  the same through its own expat handlers, but its ElementTree front end would lose the line
  numbers the .osim errors give).

Every error is the caller's class (``ModelError`` for model files, ``InputError`` otherwise) and
names the file.
"""
from __future__ import annotations

import codecs
from pathlib import Path

# -- limits ------------------------------------------------------------------------------------------
MiB = 1 << 20
#: model files (.osim, YAML models): the largest OpenSim model we know (Rajagopal 2016, full body,
#: 80 muscles with wrapping) is 1.4 MB; 64 MiB is 45 times that
MAX_MODEL_BYTES = 64 * MiB
#: study, problem and other hand-written YAML files
MAX_YAML_BYTES = 16 * MiB
#: tables (CSV, .sto, .mot, ControlSet .xml, states): 60 s of 50 columns sampled at 10 kHz is ~370 MB;
#: parsing holds about 3 times the text in memory
MAX_TABLE_BYTES = 512 * MiB
#: OpenSim tool setup files (a few kB each)
MAX_SETUP_BYTES = 16 * MiB
#: nodes of a YAML document once its aliases are expanded (a 300-muscle model is ~10^4)
MAX_YAML_NODES = 1_000_000
#: nesting of YAML collections (a model file nests 7 deep)
MAX_YAML_DEPTH = 100

_BOMS = ((codecs.BOM_UTF32_LE, "utf-32-le"), (codecs.BOM_UTF32_BE, "utf-32-be"),   # before UTF-16: FF FE 00 00
         (codecs.BOM_UTF8, "utf-8"), (codecs.BOM_UTF16_LE, "utf-16-le"), (codecs.BOM_UTF16_BE, "utf-16-be"))


def _size(n: int) -> str:
    return f"{n / MiB:.1f} MiB ({n:,} bytes)" if n >= MiB else f"{n:,} bytes"


def read_bytes(path, what: str, error, limit: int) -> bytes:
    """The content of file ``path`` (``what``: "model file", "excitation file", ...), at most ``limit``
    bytes: a longer file raises ``error`` naming its size and the limit (read in one bounded call, so a
    FIFO or ``/dev/zero`` stops there too); a missing or unreadable file raises ``error`` with the reason."""
    path = Path(path)
    try:
        if path.exists() and not path.is_file():        # a folder, a FIFO (open would wait), a device
            raise error(f"{path}: the {what} is not a regular file")
        with open(path, "rb") as f:
            data = f.read(limit + 1)
            if len(data) > limit:
                try:
                    size = f"{_size(path.stat().st_size)}" if path.is_file() else "more than that"
                except OSError:
                    size = "more than that"
                raise error(f"{path}: the {what} is {size}; the limit is {_size(limit)} "
                            f"(myodyn.io.safe_read); split the file or raise the limit")
    except OSError as e:
        raise error(f"{path}: cannot read the {what} ({e.strerror or e})") from None
    return data


def decode(data: bytes, path, what: str, error) -> str:
    """Text of ``data``: UTF-8 (a byte-order mark dropped), or UTF-16/UTF-32 with a byte-order mark.
    Other encodings raise ``error`` naming the line and column of the first byte that is not UTF-8."""
    for bom, codec in _BOMS:
        if data.startswith(bom):
            try:
                return data[len(bom):].decode(codec)
            except UnicodeDecodeError as e:
                raise error(f"{path}: the {what} starts with a {codec.upper()} byte-order mark but byte "
                            f"{e.start + len(bom)} is not {codec.upper()}") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        line = data.count(b"\n", 0, e.start) + 1
        col = e.start - (data.rfind(b"\n", 0, e.start) + 1) + 1
        raise error(f"{path}: the {what} is not UTF-8 text: byte 0x{data[e.start]:02X} at line {line}, column {col} "
                    f"(Latin-1 or Windows-1252?); myodyn reads UTF-8, or UTF-16/UTF-32 with a byte-order mark: "
                    f"save the file as UTF-8") from None
    if "\x00" in text:
        line = text.count("\n", 0, text.index("\x00")) + 1
        raise error(f"{path}: the {what} has a NUL byte at line {line}: a binary file, or UTF-16 without a "
                    f"byte-order mark? myodyn reads UTF-8, or UTF-16/UTF-32 with a byte-order mark")
    return text


def read_text(path, what: str, error, limit: int = MAX_TABLE_BYTES) -> str:
    """:func:`read_bytes` then :func:`decode`: the text of a file, size and encoding checked."""
    return decode(read_bytes(path, what, error, limit), path, what, error)


# -- YAML --------------------------------------------------------------------------------------------
class _Refused(Exception):
    """A YAML document refused by the checks below (message without the file name)."""


def _loader_class():
    import yaml
    from yaml.nodes import MappingNode, ScalarNode, SequenceNode

    class Loader(yaml.SafeLoader):
        """SafeLoader with duplicate keys refused and alias expansion and nesting bounded."""

        def __init__(self, stream):
            super().__init__(stream)
            self._expanded = {}           # id(node) -> nodes it stands for, aliases expanded
            self._depth = 0

        def compose_node(self, parent, index):
            alias = self.check_event(yaml.AliasEvent)
            if alias:
                mark = self.peek_event().start_mark
                name = self.peek_event().anchor
            self._depth += 1
            if self._depth > MAX_YAML_DEPTH:
                raise _Refused(f"line {self.peek_event().start_mark.line + 1}: collections nested more than "
                               f"{MAX_YAML_DEPTH} deep (the limit, myodyn.io.safe_read.MAX_YAML_DEPTH)")
            try:
                node = super().compose_node(parent, index)
            finally:
                self._depth -= 1
            if alias and id(node) not in self._expanded:
                raise _Refused(f"line {mark.line + 1}: alias *{name} refers to a collection that contains it "
                               f"(a recursive document)")
            if id(node) not in self._expanded:
                if isinstance(node, ScalarNode):
                    n = 1
                elif isinstance(node, SequenceNode):
                    n = 1 + sum(self._expanded[id(c)] for c in node.value)
                else:
                    n = 1 + sum(self._expanded[id(k)] + self._expanded[id(v)] for k, v in node.value)
                if n > MAX_YAML_NODES:
                    raise _Refused(f"line {node.start_mark.line + 1}: the document expands to more than "
                                   f"{MAX_YAML_NODES:,} nodes through its aliases (&anchor / *alias); the limit is "
                                   f"{MAX_YAML_NODES:,} (myodyn.io.safe_read.MAX_YAML_NODES)")
                self._expanded[id(node)] = n
            return node

        def construct_mapping(self, node, deep=False):
            if isinstance(node, MappingNode):
                seen = {}
                for key_node, _ in node.value:
                    if key_node.tag == "tag:yaml.org,2002:merge":
                        continue                      # '<<: *defaults': explicit keys may override merged ones
                    key = self.construct_object(key_node, deep=True)
                    try:
                        first = seen.get(key)
                    except TypeError:                 # an unhashable key: PyYAML's own error follows
                        continue
                    if first is not None:
                        raise _Refused(f"line {key_node.start_mark.line + 1}: key {key!r} appears twice in one "
                                       f"mapping (first at line {first}); YAML would keep only the last one")
                    seen[key] = key_node.start_mark.line + 1
            return super().construct_mapping(node, deep)

    return Loader


_LOADER = None


def load_yaml(text: str, source, what: str, error):
    """The parsed YAML document ``text`` of file ``source`` (see the module docstring for what is
    refused); errors raise ``error`` naming the file."""
    import yaml

    global _LOADER
    if _LOADER is None:
        _LOADER = _loader_class()
    loader = None
    try:
        loader = _LOADER(text)            # the reader refuses control characters here already
        return loader.get_single_data()
    except _Refused as e:
        raise error(f"{source}: {what}: {e}") from None
    except yaml.YAMLError as e:
        raise error(f"{source}: not valid YAML: {e}") from None
    except RecursionError:                 # a deep structure the composer's bound did not see (flow keys)
        raise error(f"{source}: {what}: nested too deeply to read") from None
    finally:
        if loader is not None:
            loader.dispose()


def read_yaml_file(path, what: str, error, limit: int = MAX_YAML_BYTES):
    """:func:`load_yaml` of file ``path``, read through :func:`read_text` (size and encoding checked)."""
    return load_yaml(read_text(path, what, error, limit), path, what, error)


# -- XML ---------------------------------------------------------------------------------------------
def parse_xml(path, what: str, error, limit: int, lines: bool = False):
    """The root element of XML file ``path`` (``xml.etree.ElementTree`` elements) and, with
    ``lines``, a map ``id(element) -> line`` of each start tag. A ``<!DOCTYPE`` (and so any entity),
    a file over ``limit`` bytes or malformed XML raises ``error`` naming the file and line. The encoding
    is the file's (its XML declaration or byte-order mark, else UTF-8), as XML defines it."""
    import xml.etree.ElementTree as ET
    import xml.parsers.expat

    data = read_bytes(path, what, error, limit)
    encoding = None                # the document's own (declaration, else UTF-8)
    if data.startswith(tuple(bom for bom, _ in _BOMS)):
        # expat reads UTF-16 but not UTF-32, nor a declaration that names the byte order ("UTF-16BE"):
        # decoded here by the mark, given to expat as UTF-8, whatever the declaration says
        data, encoding = decode(data, path, what, error).encode("utf-8"), "UTF-8"
    builder, where = ET.TreeBuilder(), {}
    parser = xml.parsers.expat.ParserCreate(encoding)

    def start(tag, attrs):
        el = builder.start(tag, attrs)
        if lines:
            where[id(el)] = parser.CurrentLineNumber

    def doctype(name, *_):
        raise _Refused(f"line {parser.CurrentLineNumber}: a document type declaration (<!DOCTYPE {name} ...>) is "
                       f"not accepted: myodyn reads no DTDs or entities (OpenSim files have none); remove it")

    def entity(name, *_):
        raise _Refused(f"line {parser.CurrentLineNumber}: entity declaration '{name}' is not accepted")

    parser.StartDoctypeDeclHandler = doctype
    parser.EntityDeclHandler = entity
    parser.SetParamEntityParsing(xml.parsers.expat.XML_PARAM_ENTITY_PARSING_NEVER)
    parser.StartElementHandler = start
    parser.EndElementHandler = builder.end
    parser.CharacterDataHandler = builder.data
    try:
        parser.Parse(data, True)
        root = builder.close()
    except _Refused as e:
        raise error(f"{path}: {e}") from None
    except xml.parsers.expat.ExpatError as e:
        hint = ""
        if b"encoding=" not in data[:200] and not data.startswith((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)):
            try:
                data.decode("utf-8")
            except UnicodeDecodeError:
                hint = ("; the file is not UTF-8 and has no XML declaration naming its encoding "
                        "(add <?xml version=\"1.0\" encoding=\"ISO-8859-1\"?> or save it as UTF-8)")
        raise error(f"{path}: not valid XML: {e}{hint}") from None
    except (ValueError, LookupError) as e:     # an encoding expat does not read: "multi-byte encodings are not
        # supported" (UTF-32 declared without its mark), "unknown encoding: TF-8"
        raise error(f"{path}: the {what}'s encoding cannot be read ({e}); save it as UTF-8") from None
    except (RecursionError, MemoryError):
        raise error(f"{path}: the {what} is nested too deeply to read") from None
    return (root, where) if lines else root
