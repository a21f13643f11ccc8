#!/usr/bin/env python3
"""python-udsoncan against inertiad's UDS server (tests/uds_udsoncan.rs).

udsoncan is used as a pure encoder of requests (its services' make_request)
and decoder of responses (interpret_response), with no transport: each
request goes as a hex line to the server's stdio example
(crates/diagnostics/examples/uds_stdio.rs), each response comes back the
same way. The DIDs' codecs are built from docs/diagnostics-dids.json, so the
table is checked as well; the expected physical values are the example's
estimate, and a decoded value agrees within half its DID's resolution.

    udsoncan_check.py EXAMPLE_BINARY DID_TABLE_JSON PACKAGE_VERSION

Prints each disagreement and, last, `checks: N disagreements: M`.
"""
import json
import struct
import subprocess
import sys

import udsoncan
from udsoncan import DidCodec, Response
from udsoncan.services import (
    ClearDiagnosticInformation,
    DiagnosticSessionControl,
    ECUReset,
    ReadDataByIdentifier,
    ReadDTCInformation,
    RoutineControl,
    SecurityAccess,
    TesterPresent,
    WriteDataByIdentifier,
)

binary, table_path, package_version = sys.argv[1], sys.argv[2], sys.argv[3]
server = subprocess.Popen([binary], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
checks = 0
disagreements = []
t_ns = 0


def check(what, ok, detail=""):
    global checks
    checks += 1
    if not ok:
        disagreements.append(f"{what}: {detail}")


def call(line):
    server.stdin.write(line + "\n")
    server.stdin.flush()
    response, actions = None, []
    while True:
        out = server.stdout.readline().strip()
        if out == "end":
            return response, actions
        if out.startswith("rsp ") and out != "rsp -":
            response = bytes.fromhex(out[4:])
        elif out.startswith("act "):
            actions.append(out[4:])
        elif out.startswith("err "):
            raise RuntimeError(out)


def ask(request, functional=False, suppress=None):
    """The server's response to a udsoncan Request, as a udsoncan Response."""
    global t_ns
    t_ns += 10_000_000
    payload = request.get_payload(suppress_positive_response=suppress)
    raw, actions = call(f"req {'F' if functional else 'P'} {t_ns} {payload.hex()}")
    return (Response.from_payload(raw) if raw is not None else None), actions


class TableCodec(DidCodec):
    """A DID's codec from its row of docs/diagnostics-dids.json."""

    FORMATS = {"u8": "B", "i16": "h", "u16": "H", "u32": "I"}
    NOT_AVAILABLE = {"i16": -0x8000, "u16": 0xFFFF, "u32": 0xFFFFFFFF}

    def __init__(self, row):
        self.row = row
        self.ascii = row["type"] == "ascii"
        if not self.ascii:
            self.fmt = ">" + self.FORMATS[row["type"]] * row["count"]

    def decode(self, data):
        if self.ascii:
            return data.decode("ascii")
        na = self.NOT_AVAILABLE.get(self.row["type"])
        return [None if v == na else v * self.row["factor"] for v in struct.unpack(self.fmt, data)]

    def encode(self, values):
        raw = [round(v / self.row["factor"]) for v in values]
        return struct.pack(self.fmt, *raw)

    def __len__(self):
        if self.row["length"] is None:
            raise DidCodec.ReadAllRemainingData
        return self.row["length"]


table = json.load(open(table_path))
didconfig = {int(r["did"], 16): TableCodec(r) for r in table}
by_name = {r["name"]: int(r["did"], 16) for r in table}

# The example's estimate (crates/diagnostics/examples/uds_stdio.rs).
expected = {
    "estimate_state_and_reason": [3, 3],  # DEGRADED, door_open
    "vehicle_mass": [1765.34],
    "payload_mass": [-3.26],
    "cog_x": [1.2345],
    "cog_y": [-0.0123],
    "cog_z": [0.5678],
    "inertia_xx": [612.345],
    "inertia_yy": [2750.0],
    "inertia_zz": [3100.5],
    "vehicle_mass_sigma": [4.2],
    "payload_mass_sigma": [4.2],
    "cog_x_sigma": [0.01],
    "cog_y_sigma": [0.002],
    "cog_z_sigma": [0.03],
    "inertia_xx_sigma": [20.0],
    "inertia_yy_sigma": [90.0],
    "inertia_zz_sigma": [100.0],
    "seat_masses": [80.04, 0.0, 75.5, 12.0] + [None] * 6,
    "seat_mass_sigmas": [5.0, 5.0, 6.0, 2.0] + [None] * 6,
    "input_statistics": [0, 0, 0, 0, 0],
    "sensor_offsets": [0.0, 0.0, 0.0, 0.0],
}


def agree(name, got, want):
    factor = next(r["factor"] for r in table if r["name"] == name)
    ok = len(got) == len(want) and all(
        (g is None and w is None) or (g is not None and w is not None and abs(g - w) <= factor / 2 + 1e-9)
        for g, w in zip(got, want)
    )
    check(f"DID {name}", ok, f"{got} != {want}")


# DiagnosticSessionControl: P2 and P2* as udsoncan reads them (s).
r, _ = ask(DiagnosticSessionControl.make_request(DiagnosticSessionControl.Session.extendedDiagnosticSession))
DiagnosticSessionControl.interpret_response(r)
check("DSC session echo", r.service_data.session_echo == 3, r.service_data.session_echo)
check("DSC P2", abs(r.service_data.p2_server_max - 0.050) < 1e-9, r.service_data.p2_server_max)
check("DSC P2*", abs(r.service_data.p2_star_server_max - 5.0) < 1e-9, r.service_data.p2_star_server_max)

# ReadDataByIdentifier, several DIDs a request; text DIDs last.
numbers = [n for n in expected]
for chunk in (numbers[:9], numbers[9:]):
    dids = [by_name[n] for n in chunk]
    r, _ = ask(ReadDataByIdentifier.make_request(dids, didconfig))
    check("RDBI positive", r.positive, r.code_name)
    ReadDataByIdentifier.interpret_response(r, dids, didconfig)
    for n in chunk:
        agree(n, r.service_data.values[by_name[n]], expected[n])
for name, want in [("active_session", [3])]:
    r, _ = ask(ReadDataByIdentifier.make_request([by_name[name]], didconfig))
    ReadDataByIdentifier.interpret_response(r, [by_name[name]], didconfig)
    check("RDBI active session", r.service_data.values[by_name[name]] == want, r.service_data.values)
for name, want in [("vin", "WVWZZZ1JZXW000001"), ("spare_part_number", "IN-4711"),
                   ("serial_number", "SN0001"), ("software_version", package_version)]:
    dids = [by_name["active_session"], by_name[name]]
    r, _ = ask(ReadDataByIdentifier.make_request(dids, didconfig))
    ReadDataByIdentifier.interpret_response(r, dids, didconfig)
    check(f"RDBI {name}", r.service_data.values[by_name[name]] == want, r.service_data.values)

# WriteDataByIdentifier locked: securityAccessDenied.
offsets = [1.0, -1.0, 0.01, 327.67]
r, _ = ask(WriteDataByIdentifier.make_request(by_name["sensor_offsets"], offsets, didconfig))
check("WDBI locked", not r.positive and r.code == Response.Code.SecurityAccessDenied, r.code_name)

# SecurityAccess: seed, a wrong key, the right key.
r, _ = ask(SecurityAccess.make_request(1, SecurityAccess.Mode.RequestSeed))
SecurityAccess.interpret_response(r, SecurityAccess.Mode.RequestSeed)
seed = r.service_data.seed
check("seed length", len(seed) == 4, seed.hex())
r, _ = ask(SecurityAccess.make_request(1, SecurityAccess.Mode.SendKey, data=b"\x00\x00\x00\x00"))
check("wrong key", not r.positive and r.code == Response.Code.InvalidKey, r.code_name)
r, _ = ask(SecurityAccess.make_request(1, SecurityAccess.Mode.RequestSeed))
SecurityAccess.interpret_response(r, SecurityAccess.Mode.RequestSeed)
key = bytes(b ^ 0x5A for b in r.service_data.seed)
r, _ = ask(SecurityAccess.make_request(1, SecurityAccess.Mode.SendKey, data=key))
SecurityAccess.interpret_response(r, SecurityAccess.Mode.SendKey)
check("right key", r.positive and r.service_data.security_level_echo == 2, r.code_name)

# WriteDataByIdentifier unlocked, read back.
r, actions = ask(WriteDataByIdentifier.make_request(by_name["sensor_offsets"], offsets, didconfig))
WriteDataByIdentifier.interpret_response(r)
check("WDBI echo", r.service_data.did_echo == by_name["sensor_offsets"], r.service_data.did_echo)
check("WDBI action", actions == ["PersistOffsets(SensorOffsets([100, -100, 1, 32767]))"], actions)
dids = [by_name["sensor_offsets"]]
r, _ = ask(ReadDataByIdentifier.make_request(dids, didconfig))
ReadDataByIdentifier.interpret_response(r, dids, didconfig)
agree("sensor_offsets", r.service_data.values[dids[0]], offsets)

# RoutineControl 0xF000: refused while the vehicle's condition is unknown,
# then pending, then the fit's result.
mass = struct.pack(">H", round(1765.3 / 0.1))
start = RoutineControl.make_request(0xF000, RoutineControl.ControlType.startRoutine, data=mass)
r, _ = ask(start)
check("zeroing refused", not r.positive and r.code == Response.Code.ConditionsNotCorrect, r.code_name)
call("stand")
r, actions = ask(start)
check("zeroing pending", not r.positive and r.code == Response.Code.RequestCorrectlyReceived_ResponsePending, r.code_name)
check("zeroing action", actions == ["RunCalibrationFit { weighed_mass_kg: 1765.3000000000002 }"], actions)
t_ns += 1_000_000
raw, actions = call(f"fit {t_ns} ok")
r = Response.from_payload(raw)
RoutineControl.interpret_response(r)
check("zeroing echo", (r.service_data.control_type_echo, r.service_data.routine_id_echo) == (1, 0xF000),
      (r.service_data.control_type_echo, r.service_data.routine_id_echo))
status, *values = struct.unpack(">B4h4H", r.service_data.routine_status_record)
got = [v * 0.01 for v in values]
want = [1.234, -0.5, 0.0, 12.0, 0.05, 0.05, 0.06, 0.1]
check("zeroing result", status == 0 and all(abs(g - w) <= 0.005 + 1e-9 for g, w in zip(got, want)), (status, got))
r, _ = ask(RoutineControl.make_request(0xF000, RoutineControl.ControlType.requestRoutineResults))
RoutineControl.interpret_response(r)
check("zeroing results", r.service_data.routine_status_record == Response.from_payload(raw).data[3:],
      r.service_data.routine_status_record.hex())
r, actions = ask(RoutineControl.make_request(0xF001, RoutineControl.ControlType.startRoutine))
RoutineControl.interpret_response(r)
check("forget the load", r.positive and actions == ["ForgetLoad"], (r.code_name, actions))
r, _ = ask(RoutineControl.make_request(0xF000, RoutineControl.ControlType.stopRoutine))
check("stop, not running", not r.positive and r.code == Response.Code.RequestSequenceError, r.code_name)

# ReadDTCInformation and ClearDiagnosticInformation.
call("dtc SuspensionStale 1")
call("dtc CalibrationNeverDone 1")
call("dtc CalibrationNeverDone 0")
sub = ReadDTCInformation.Subfunction
r, _ = ask(ReadDTCInformation.make_request(sub.reportNumberOfDTCByStatusMask, status_mask=0x08))
ReadDTCInformation.interpret_response(r, sub.reportNumberOfDTCByStatusMask)
check("DTC count", r.service_data.dtc_count == 2, r.service_data.dtc_count)
check("DTC format", r.service_data.dtc_format == udsoncan.Dtc.Format.ISO14229_1, r.service_data.dtc_format)
check("DTC availability", r.service_data.status_availability.get_byte_as_int() == 0xFF, "")
r, _ = ask(ReadDTCInformation.make_request(sub.reportDTCByStatusMask, status_mask=0x01))
ReadDTCInformation.interpret_response(r, sub.reportDTCByStatusMask)
got = [(d.id, d.status.get_byte_as_int()) for d in r.service_data.dtcs]
# U1100-87 failed: every bit but the two testNotCompleted ones (0xAF).
check("DTCs failing", got == [(0xD10087, 0xAF)], got)
r, _ = ask(ReadDTCInformation.make_request(sub.reportSupportedDTCs))
ReadDTCInformation.interpret_response(r, sub.reportSupportedDTCs)
got = {d.id: d.status.get_byte_as_int() for d in r.service_data.dtcs}
check("DTCs supported", len(got) == 15 and got[0x522054] == 0x2E and got[0xD10187] == 0x50 and got[0xD10383] == 0x50, got)
r, actions = ask(ClearDiagnosticInformation.make_request(0xFFFFFF))
ClearDiagnosticInformation.interpret_response(r)
check("clear", r.positive and actions == ["DtcsCleared"], (r.code_name, actions))
r, _ = ask(ReadDTCInformation.make_request(sub.reportNumberOfDTCByStatusMask, status_mask=0x2F))
ReadDTCInformation.interpret_response(r, sub.reportNumberOfDTCByStatusMask)
check("DTC count after clear", r.service_data.dtc_count == 0, r.service_data.dtc_count)

# TesterPresent, the suppress bit, ECUReset.
r, _ = ask(TesterPresent.make_request())
TesterPresent.interpret_response(r)
check("tester present", r.positive, r.code_name)
r, _ = ask(TesterPresent.make_request(), suppress=True)
check("tester present suppressed", r is None, r)
r, actions = ask(ECUReset.make_request(ECUReset.ResetType.hardReset))
ECUReset.interpret_response(r)
check("hard reset", r.service_data.reset_type_echo == 1 and actions == ["RestartEstimator"], actions)
r, _ = ask(ECUReset.make_request(ECUReset.ResetType.softReset))
check("soft reset", not r.positive and r.code == Response.Code.SubFunctionNotSupported, r.code_name)

# The default session again: NRCs, physical and functional.
r, _ = ask(SecurityAccess.make_request(1, SecurityAccess.Mode.RequestSeed))
check("0x7F", not r.positive and r.code == Response.Code.ServiceNotSupportedInActiveSession, r.code_name)
r, _ = ask(SecurityAccess.make_request(1, SecurityAccess.Mode.RequestSeed), functional=True)
check("0x7F functional", r is None, r)
r, _ = ask(RoutineControl.make_request(0xF000, RoutineControl.ControlType.startRoutine, data=mass))
check("0x7E", not r.positive and r.code == Response.Code.SubFunctionNotSupportedInActiveSession, r.code_name)
r, _ = ask(ReadDataByIdentifier.make_request([0x1234], {0x1234: "B"}))
check("0x31", not r.positive and r.code == Response.Code.RequestOutOfRange, r.code_name)
r, _ = ask(ReadDataByIdentifier.make_request([0x1234], {0x1234: "B"}), functional=True)
check("0x31 functional", r is None, r)
r, _ = ask(DiagnosticSessionControl.make_request(DiagnosticSessionControl.Session.programmingSession))
check("0x12", not r.positive and r.code == Response.Code.SubFunctionNotSupported, r.code_name)

server.stdin.close()
server.wait()
for d in disagreements:
    print("disagreement:", d)
print(f"checks: {checks} disagreements: {len(disagreements)}")
