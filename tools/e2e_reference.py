#!/usr/bin/env python3
"""The reference side of tests/e2e_cantools.rs: cantools' AUTOSAR E2E CRCs
and SecOC authenticator, on cases read from standard input, one a line:

  p2 PAYLOAD_HEX DATA_ID      -> cantools.autosar.compute_profile2_crc
  p5 PAYLOAD_HEX DATA_ID      -> cantools.autosar.compute_profile5_crc
  secoc DATA_ID PAYLOAD_LEN FRESHNESS_BITS FRESHNESS_TX_BITS MAC_BITS KEY_HEX PAYLOAD_HEX FRESHNESS
                              -> cantools.autosar.apply_authenticator, the
                                 authenticator AES-128-CMAC (the
                                 cryptography package)
  sync DATA_ID KEY_HEX TRIP RESET
                              -> Toyota's synchronisation message as
                                 opendbc's build_sync_mac authenticates it
                                 and its SECOC_SYNCHRONIZATION lays it out

Each answer is a line: the CRC in decimal, or the secured PDU in hex.
Exit 2 with "not installed" when cantools or cryptography is missing
(tools/install-test-deps.sh installs both).
"""
import struct
import sys

try:
    from cantools.autosar import apply_authenticator, compute_profile2_crc, compute_profile5_crc
    from cantools.database.can.formats.arxml.message_specifics import AutosarMessageSpecifics
    from cantools.database.can.formats.arxml.secoc_properties import AutosarSecOCProperties
    from cantools.database.can.message import Message
    from cryptography.hazmat.primitives.ciphers import algorithms
    from cryptography.hazmat.primitives.cmac import CMAC
except ImportError as e:
    print(f"cantools or cryptography not installed: {e}", file=sys.stderr)
    sys.exit(2)


def secoc(data_id, payload_len, fv_bits, fv_tx_bits, mac_bits, key_hex, payload_hex, fv):
    spec = AutosarMessageSpecifics()
    # cantools fills these from an ARXML file's SecOC properties.
    spec._secoc = AutosarSecOCProperties("AES-CMAC", "FV", payload_len, data_id, mac_bits, fv_bits, fv_tx_bits)
    length = payload_len + (fv_tx_bits + mac_bits + 7) // 8
    msg = Message(0x100, "SECURED", length, [], autosar_specifics=spec)
    key = bytes.fromhex(key_hex)

    def authenticator(_msg, data, _fv):
        mac = CMAC(algorithms.AES(key))
        mac.update(bytes(data))
        return mac.finalize()

    raw = bytes.fromhex(payload_hex) + bytes(length - payload_len)
    return apply_authenticator(raw, msg, authenticator, fv).hex()


def sync(data_id, key_hex, trip, reset):
    # opendbc/car/secoc.py build_sync_mac: the CMAC of the data ID, the trip
    # counter and the reset counter shifted left by 12 in 32 bits, its last
    # byte dropped; the first 28 bits of it after TRIP_CNT (16 bits) and
    # RESET_CNT (20) in toyota_secoc_pt.dbc's SECOC_SYNCHRONIZATION.
    to_auth = struct.pack(">H", data_id) + struct.pack(">H", trip) + struct.pack(">I", reset << 12)[:-1]
    mac = CMAC(algorithms.AES(bytes.fromhex(key_hex)))
    mac.update(to_auth)
    authenticator = int(mac.finalize().hex()[:7], 16)
    return ((trip << 48) | (reset << 28) | authenticator).to_bytes(8, "big").hex()


for line in sys.stdin:
    f = line.split()
    if not f:
        continue
    if f[0] == "p2":
        print(compute_profile2_crc(bytes.fromhex(f[1]), int(f[2])))
    elif f[0] == "p5":
        print(compute_profile5_crc(bytes.fromhex(f[1]), int(f[2])))
    elif f[0] == "secoc":
        print(secoc(*map(int, f[1:6]), f[6], f[7], int(f[8])))
    elif f[0] == "sync":
        print(sync(int(f[1]), f[2], int(f[3]), int(f[4])))
    else:
        sys.exit(f"unknown case {f[0]!r}")
