#!/usr/bin/env python3
# Journal seeds of tests/fuzz/corpus/compact_state_reader/ from a JSON state of one sensor:
#   imucal state show --json state_70s.cbor > s.json; tests/fuzz/make_journal_seeds.py s.json DIR [BASE]
# Makes journal seeds for fuzz_compact_state_reader from a JSON state file: entries of an empty
# base (generation G), encoded as nlohmann's to_cbor does (sorted keys, minimal ints, a double as
# a 4-byte float when exact).
import json, struct, sys
def head(major, n):
    if n < 24: return bytes([major << 5 | n])
    for ai, fmt in ((24, '>B'), (25, '>H'), (26, '>I'), (27, '>Q')):
        if n < (1 << (8 * struct.calcsize(fmt))): return bytes([major << 5 | ai]) + struct.pack(fmt, n)
def enc(v):
    if v is None: return b'\xf6'
    if v is True: return b'\xf5'
    if v is False: return b'\xf4'
    if isinstance(v, int): return head(0, v) if v >= 0 else head(1, -1 - v)
    if isinstance(v, float):
        f = struct.unpack('>f', struct.pack('>f', v))[0]
        return b'\xfa' + struct.pack('>f', v) if f == v else b'\xfb' + struct.pack('>d', v)
    if isinstance(v, str):
        b = v.encode(); return head(3, len(b)) + b
    if isinstance(v, list): return head(4, len(v)) + b''.join(enc(x) for x in v)
    if isinstance(v, dict):
        ks = sorted(v.keys(), key=lambda k: k.encode())
        return head(5, len(v)) + b''.join(enc(k) + enc(v[k]) for k in ks)
def fnv(b):
    h = 0xcbf29ce484222325
    for c in b: h = ((h ^ c) * 0x100000001b3) & 0xffffffffffffffff
    return 'fnv1a64:%016x' % h
def sealed(d):
    d = dict(d); d['checksum'] = fnv(enc(d)); return b'\xd9\xd9\xf7' + enc(d)
st = json.load(open(sys.argv[1]))
G = 4242
s = st['sensors'][0]
e1 = {'format': 'imucal.state-journal/1', 'generation': G, 'seq': 1, 'writer': st['writer'],
      'settings': st['settings'], 'ids': [s['id']], 'sensors': [s]}
e2 = dict(e1, seq=2, sensors=[])
open(sys.argv[2] + '/journal_two_entries.cbor', 'wb').write(sealed(e1) + sealed(e2))
j = sealed(e1) + sealed(e2)
open(sys.argv[2] + '/journal_cut_short.cbor', 'wb').write(j[:len(j) - 7])
if len(sys.argv) > 3:  # a base of generation G for the journal (a check of this encoder)
    base = {'format': 'imucal.state/1', 'generation': G, 'writer': st['writer'], 'settings': st['settings'], 'sensors': []}
    open(sys.argv[3], 'wb').write(sealed(base))
