"""HID report descriptors (HID 1.11, section 6.2.2), parsed into fields with bit positions.

The rules follow the Linux kernel's parser, which every tablet's firmware is written against:
- global items, saved and restored by Push and Pop;
- local usages (single, extended 32-bit, or Minimum..Maximum ranges), cleared after each main item;
  when Report Count exceeds the usages, the last usage repeats;
- Logical (and Physical) Minimum and Maximum are signed; a Maximum is read unsigned when its Minimum
  is 0 or more (firmware writes 32999 as ``26 e7 80``);
- numbered reports (any Report ID declared) carry the ID in their first byte, and field bit offsets
  count from the byte after it;
- long items are skipped; a descriptor that ends inside an item, pops an empty stack or closes a
  collection that is not open is rejected with the byte offset.
"""

from __future__ import annotations

from dataclasses import dataclass, field

INPUT, OUTPUT, FEATURE = "input", "output", "feature"
_MAIN = {0x8: INPUT, 0x9: OUTPUT, 0xB: FEATURE}

# Input/Output/Feature flag bits
CONSTANT, VARIABLE, RELATIVE, NULL_STATE = 0x01, 0x02, 0x04, 0x40


class DescriptorError(ValueError):
    """A descriptor that cannot be parsed; the message says what and at which byte."""


@dataclass(frozen=True)
class Field:
    kind: str  # input, output or feature
    report_id: int  # 0 for unnumbered reports
    usage: int  # page << 16 | id
    bit: int  # offset in the report's data (after the Report ID byte)
    size: int  # bits
    logical_min: int
    logical_max: int
    physical_min: int
    physical_max: int
    unit: int
    unit_exp: int
    flags: int
    application: int  # the usage of the top-level collection it is in
    collections: tuple[int, ...] = ()  # usages of the collections it is in, outermost first

    @property
    def page(self) -> int:
        return self.usage >> 16

    @property
    def is_constant(self) -> bool:
        return bool(self.flags & CONSTANT)

    @property
    def is_variable(self) -> bool:
        return bool(self.flags & VARIABLE)

    def read(self, data: bytes | bytearray) -> int:
        """The raw value from a report's data (sign-extended when the logical range is signed)."""
        end = self.bit + self.size
        if end > len(data) * 8:
            raise IndexError("report too short for this field")
        first, last = self.bit // 8, (end - 1) // 8
        chunk = int.from_bytes(data[first : last + 1], "little")
        value = (chunk >> (self.bit % 8)) & ((1 << self.size) - 1)
        if self.logical_min < 0 and value >> (self.size - 1):
            value -= 1 << self.size
        return value


@dataclass
class _Globals:
    usage_page: int = 0
    logical_min: int = 0
    logical_max: int = 0
    physical_min: int = 0
    physical_max: int = 0
    unit_exp: int = 0
    unit: int = 0
    report_size: int = 0
    report_id: int = 0
    report_count: int = 0
    logical_max_raw: tuple[int, int] = (0, 0)  # value and size, to reread unsigned
    physical_max_raw: tuple[int, int] = (0, 0)

    def copy(self) -> _Globals:
        return _Globals(**self.__dict__)


@dataclass
class ReportDescriptor:
    data: bytes
    fields: list[Field] = field(default_factory=list)
    numbered: bool = False
    sizes: dict[tuple[str, int], int] = field(default_factory=dict)  # (kind, id) -> bits

    def report_bytes(self, kind: str, report_id: int) -> int:
        """Whole length of a report, its ID byte included when reports are numbered."""
        return (self.sizes.get((kind, report_id), 0) + 7) // 8 + (1 if self.numbered else 0)

    def inputs(self, report_id: int) -> list[Field]:
        return [f for f in self.fields if f.kind == INPUT and f.report_id == report_id]

    @property
    def input_ids(self) -> list[int]:
        return sorted({f.report_id for f in self.fields if f.kind == INPUT})


MAX_REPORT_BITS = 8 * 4096  # hidapi's bound on a report, and on a descriptor


def _signed(value: int, size: int) -> int:
    bits = size * 8
    return value - (1 << bits) if bits and value >> (bits - 1) else value


def parse(data: bytes | bytearray | list[int]) -> ReportDescriptor:
    raw = bytes(data)
    desc = ReportDescriptor(raw)
    g = _Globals()
    stack: list[_Globals] = []
    usages: list[int] = []
    usage_min: int | None = None
    collections: list[int] = []
    offsets: dict[tuple[str, int], int] = {}
    i = 0
    while i < len(raw):
        prefix = raw[i]
        if prefix == 0xFE:  # a long item: skip it
            if i + 2 >= len(raw):
                raise DescriptorError(f"byte {i}: a long item runs past the end")
            i += 3 + raw[i + 1]
            continue
        size = (0, 1, 2, 4)[prefix & 3]
        kind, tag = (prefix >> 2) & 3, prefix >> 4
        if i + 1 + size > len(raw):
            raise DescriptorError(f"byte {i}: item 0x{prefix:02x} runs past the end")
        value = int.from_bytes(raw[i + 1 : i + 1 + size], "little")
        at = i
        i += 1 + size
        if kind == 1:  # global
            if tag == 0x0:
                g.usage_page = value
            elif tag == 0x1:
                g.logical_min = _signed(value, size)
            elif tag == 0x2:
                g.logical_max_raw = (value, size)
            elif tag == 0x3:
                g.physical_min = _signed(value, size)
            elif tag == 0x4:
                g.physical_max_raw = (value, size)
            elif tag == 0x5:
                g.unit_exp = value - 16 if value & 0xF > 7 else value & 0xF
            elif tag == 0x6:
                g.unit = value
            elif tag == 0x7:
                g.report_size = value
            elif tag == 0x8:
                if value == 0:
                    raise DescriptorError(f"byte {at}: Report ID 0 is reserved")
                g.report_id, desc.numbered = value, True
            elif tag == 0x9:
                g.report_count = value
            elif tag == 0xA:
                stack.append(g.copy())
            elif tag == 0xB:
                if not stack:
                    raise DescriptorError(f"byte {at}: Pop without a Push")
                g = stack.pop()
        elif kind == 2:  # local
            full = value if size == 4 else (g.usage_page << 16) | value
            if tag == 0x0:
                usages.append(full)
            elif tag == 0x1:
                usage_min = full
            elif tag == 0x2 and usage_min is not None:
                if full - usage_min > 0xFFFF or len(usages) + full - usage_min > 0xFFFF:
                    raise DescriptorError(f"byte {at}: a usage range of {full - usage_min}")
                usages.extend(range(usage_min, full + 1))
                usage_min = None
        elif kind == 0:  # main
            if tag in _MAIN:
                _add_fields(desc, g, _MAIN[tag], value, usages, collections, offsets)
            elif tag == 0xA:
                collections.append(usages[0] if usages else 0)
            elif tag == 0xC:
                if not collections:
                    raise DescriptorError(f"byte {at}: End Collection with none open")
                collections.pop()
            usages, usage_min = [], None
    if collections:
        raise DescriptorError(f"the descriptor ends with {len(collections)} collection(s) open")
    desc.sizes = offsets
    return desc


def _range_max(minimum: int, raw: tuple[int, int]) -> int:
    value, size = raw
    return value if minimum >= 0 else _signed(value, size)


def _add_fields(
    desc: ReportDescriptor,
    g: _Globals,
    kind: str,
    flags: int,
    usages: list[int],
    collections: list[int],
    offsets: dict[tuple[str, int], int],
) -> None:
    key = (kind, g.report_id)
    bit = offsets.get(key, 0)
    if bit + g.report_size * g.report_count > MAX_REPORT_BITS:  # before a field is made
        raise DescriptorError(
            f"report 0x{g.report_id:02x} would be longer than {MAX_REPORT_BITS // 8} bytes "
            f"(Report Size {g.report_size} x Report Count {g.report_count})"
        )
    lmax = _range_max(g.logical_min, g.logical_max_raw)
    pmax = _range_max(g.physical_min, g.physical_max_raw)
    if g.physical_min == 0 and pmax == 0:  # no physical range given: the logical one
        pmin_v, pmax_v = g.logical_min, lmax
    else:
        pmin_v, pmax_v = g.physical_min, pmax
    application = collections[0] if collections else 0
    for n in range(g.report_count):
        if flags & VARIABLE and usages:
            usage = usages[min(n, len(usages) - 1)]
        else:
            usage = usages[0] if usages else 0
        desc.fields.append(
            Field(
                kind,
                g.report_id,
                usage,
                bit,
                g.report_size,
                g.logical_min,
                lmax,
                pmin_v,
                pmax_v,
                g.unit,
                g.unit_exp,
                flags,
                application,
                tuple(collections),
            )
        )
        bit += g.report_size
    offsets[key] = bit
