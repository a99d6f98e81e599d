#!/usr/bin/python3
"""Writes the synthetic seeds of corpus/frame_parser, corpus/line_parser and corpus/liggghts_dump.
The first byte of a parser seed is the fuzz target's control byte (chunk size, expected channels).
The other seeds (calibration records, DEM configurations, CSV files, results files) were written by
silo itself or copied from data_samples/ (docs/testing.md, "Fuzzing")."""
import os
import struct

here = os.path.dirname(os.path.abspath(__file__))


def crc16(data, crc=0xFFFF):
    for b in data:
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else crc << 1
            crc &= 0xFFFF
    return crc


def frame(seq, t_us, counts, status=0, wide=False):
    layout = len(counts) | (0x80 if wide else 0)
    body = bytes([layout]) + struct.pack('<II', seq, t_us)
    for c in counts:
        body += struct.pack('<i', c) if wide else struct.pack('<i', c)[:3]
    body += bytes([status])
    return b'\xa5\x5a' + body + struct.pack('<H', crc16(body))


def write(folder, name, data):
    os.makedirs(os.path.join(here, 'corpus', folder), exist_ok=True)
    with open(os.path.join(here, 'corpus', folder, name), 'wb') as f:
        f.write(data)


clean = b''.join(frame(i, 1000 * i, [7000 + i, -3000 - i]) for i in range(8))
write('frame_parser', 'clean_2ch', b'\x05' + clean)
write('frame_parser', 'wide_8ch', b'\x83' + b''.join(frame(i, 1000 * i, [i << 24] * 8, wide=True) for i in range(4)))
defects = bytearray(clean)
defects[30] ^= 0xFF                      # a CRC error
defects = bytes(defects[:60]) + b'\x00\x13\xa5' + bytes(defects[60:])  # junk before a sync
defects += frame(20, 20000, [1, 2], status=0x81)  # a gap, overflow and stale flags
defects += frame(20, 20000, [1, 2])       # a duplicate
defects += frame(0, 0, [1, 2])            # a device restart
defects += frame(1, 0xFFFFFF00, [1, 2])   # a timestamp jump
defects += clean[:9]                      # truncated at the end
write('frame_parser', 'defects', b'\x8c' + defects)
write('frame_parser', 'wrap', b'\x01' + frame(0xFFFFFFFF, 0xFFFFFC18, [0, 0]) + frame(0, 0, [0, 0]))

lines = ''.join(f'{i},{1000 * i},{7000 + i},{-3000 - i}\n' for i in range(8))
write('line_parser', 'clean', b'\x03' + lines.encode())
write('line_parser', 'defects', b'\x91' + (
    '# firmware 1.2\n' + lines[:30] + 'garbage line\n12,12000,1,2,129\n12,12000,1,2\n3,3000,1\n'
    '4,4000,99999999999999999999,1\n5,5000,1,2,3,4,5,6,7,8,9\r\n6,6000,-8388608,8388607\n7,7000,1').encode())

atoms = ("ITEM: TIMESTEP\n100\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS ff ff ff\n-0.03 0.03\n-0.03 0.03\n"
         "-0.02 0.3\nITEM: ATOMS id type x y z vx vy vz omegax omegay omegaz radius mass\n"
         "1 1 0.001 0.002 0.05 0 0 -0.1 0 0 0 0.003 1.1e-4\n2 1 -0.01 0.004 0.06 0 0 -0.2 0 0 0 0.003 1.1e-4\n")
write('liggghts_dump', 'atoms.dump', atoms.encode())
local = ("ITEM: TIMESTEP\n100\nITEM: NUMBER OF ENTRIES\n1\nITEM: BOX BOUNDS ff ff ff\n-0.03 0.03\n-0.03 0.03\n"
         "-0.02 0.3\nITEM: ENTRIES " + ' '.join(f'c_pc[{i}]' for i in range(1, 14)) + "\n"
         + ' '.join(str(0.1 * i) for i in range(13)) + "\n")
write('liggghts_dump', 'local.dump', local.encode())
write('liggghts_dump', 'minimal.dump',
      b"ITEM: TIMESTEP\n7\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS ff ff ff\n0 1\n0 1\n0 1\nITEM: ATOMS id x radius\n5 0.5 0.1\n")
