#!/usr/bin/env python3
"""Write the output contract's DBC files, version 2.0: dbc/inertiad.dbc
(classic CAN, E2E Profile 2), dbc/inertiad_fd.dbc (CAN FD, E2E Profile 5)
and dbc/mpv7_inertiad.dbc (the seven-seat MPV's, classic CAN), from one
table, so that the three keep the same signals, scalings and comments.

Every VIPE_* message starts with its E2E header: on classic CAN the Profile 2
CRC (CRC-8H2F) in byte 0 and the 4-bit counter (`AliveCounter`) in the low
nibble of byte 1, the data after it from bit 12 on; on CAN FD the Profile 5
CRC-16 in bytes 0-1 (little endian) and the 8-bit counter in byte 2, the same
data 12 bits later (from bit 24 on), in a 16-byte frame: E2E covers bytes
0-11, bytes 12-15 hold SecOC's freshness and authenticator (0 when it is
off; docs/e2e.md). Data IDs follow from the message's identifier: Profile
2's list for the counter value c is 16 * (ID mod 16) + c, Profile 5's data
ID is the identifier itself (crates/gateway/src/protection.rs,
`output_profile`).

Usage: python3 tools/make_output_dbc.py   (writes the three files)
Check: python3 tools/check_dbc.py dbc/inertiad.dbc dbc/inertiad_fd.dbc dbc/mpv7_inertiad.dbc
"""

import os

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")

STATES = '0 "INIT" 1 "CONVERGING" 2 "VALID" 3 "DEGRADED" 4 "FAULT"'


# A signal: (name, bits, factor, lo, hi, unit, signed, comment)
def s(name, bits, factor, lo, hi, unit, comment, signed=False):
    return (name, bits, factor, lo, hi, unit, signed, comment)


STATE_COMMENT = (
    "State of the vehicle mass, the payload and the planar centre of gravity (CogX, CogY) "
    "and of the seat masses: INIT until the input filters have settled, CONVERGING while the "
    "estimate moves, VALID when steady, DEGRADED when an input is stale, out of range, "
    "implausible or fails its E2E check, FAULT when no estimate can be made."
)
HEIGHT_COMMENT = (
    "State of the centre of gravity's height (CogZ) and of the moments of inertia, in the "
    "values of EstimateState: they may still be CONVERGING (or DEGRADED) while the mass and "
    "the planar COG are VALID, never VALID while EstimateState is not."
)
FUEL_COMMENT = (
    "Mass of the fuel in the tank where the configuration has a fuel point (measured from "
    "the fuel level, known or estimated); 409.5 (raw 4095, NotAvailable) where it has none."
)

SEAT_NAMES = {
    "Driver": "the driver seat",
    "FrontPassenger": "the front passenger seat",
    "RearLeft": "the rear left seat",
    "RearCenter": "the rear centre seat",
    "RearRight": "the rear right seat",
    "SecondRowLeft": "the second-row left seat",
    "SecondRowCenter": "the second-row centre seat",
    "SecondRowRight": "the second-row right seat",
    "ThirdRowLeft": "the third-row left seat",
    "ThirdRowRight": "the third-row right seat",
}


def point_mass(name, luggage_text):
    if name == "Luggage":
        return s("MassLuggage", 12, 1, 0, 4095, "kg", "Mass in " + luggage_text + ".")
    return s("Mass" + name, 8, 1, 0, 250, "kg", "Mass on " + SEAT_NAMES[name] + ".")


def point_sigma(name, luggage_text):
    where = luggage_text if name == "Luggage" else SEAT_NAMES[name]
    return [
        s("Occupied" + name, 1, 1, 0, 1, "",
          "1 when the estimate puts a mass of at least 1 kg in " + where
          + " (a seat: someone or something on it)."),
        s("SigmaMass" + name, 7, 0.5, 0, 63.5, "kg",
          "One-sigma uncertainty of Mass" + name + "."),
    ]


def messages(vehicle):
    """(name, id, signals, comment) in broadcast order."""
    if vehicle == "mpv7":
        base = 0x5B0
        points = [["Driver", "FrontPassenger", "SecondRowLeft", "SecondRowCenter",
                   "SecondRowRight", "ThirdRowLeft"], ["ThirdRowRight", "Luggage"]]
        luggage = "the luggage space behind the third row"
        ids = {"VIPE_Mass": 0x5B0, "VIPE_Cog": 0x5B1, "VIPE_Inertia": 0x5B2,
               "VIPE_Occupancy": 0x5B3, "VIPE_Occupancy2": 0x5B4, "VIPE_Uncertainty": 0x5B5,
               "VIPE_UncertaintyInertia": 0x5B6, "VIPE_SeatSigma": 0x5B7,
               "VIPE_SeatSigma2": 0x5B8}
    else:
        base = 0x6A0
        points = [["Driver", "FrontPassenger", "RearLeft", "RearCenter", "RearRight", "Luggage"]]
        luggage = "the luggage compartment"
        # 0x6A5 stays free for a VIPE_Occupancy2 (a vehicle with more points).
        ids = {"VIPE_Mass": 0x6A0, "VIPE_Cog": 0x6A1, "VIPE_Inertia": 0x6A2,
               "VIPE_Occupancy": 0x6A3, "VIPE_Uncertainty": 0x6A4,
               "VIPE_UncertaintyInertia": 0x6A6, "VIPE_SeatSigma": 0x6A7}
    del base
    out = [
        ("VIPE_Mass", [
            s("EstimateState", 4, 1, 0, 4, "", STATE_COMMENT),
            s("VehicleMass", 16, 0.1, 0, 6500, "kg", "Estimated mass of the loaded vehicle."),
            s("PayloadMass", 16, 0.1, -500, 3000, "kg",
              "Estimated payload: loaded vehicle mass minus empty vehicle mass; slightly "
              "negative values are possible near empty.", signed=True),
            s("HeightState", 4, 1, 0, 4, "", HEIGHT_COMMENT),
            s("FuelMass", 12, 0.1, 0, 409.5, "kg", FUEL_COMMENT),
        ], "Mass estimate, the estimator's states and the fuel's mass"),
        ("VIPE_Cog", [
            s("Pad", 4, 1, 0, 15, "", "Reserved, sent as 0."),
            s("CogX", 16, 0.001, 0, 5, "m",
              "Distance of the centre of gravity behind the front axle, positive rearward."),
            s("CogY", 16, 0.001, -1, 1, "m",
              "Lateral offset of the centre of gravity from the vehicle centre line, positive "
              "to the left (ISO 8855).", signed=True),
            s("CogZ", 16, 0.001, 0, 2.5, "m",
              "Height of the centre of gravity above the ground plane (state: HeightState)."),
        ], "Centre of gravity of the loaded vehicle. Reference point: centre of the front "
           "axle on the ground plane"),
        ("VIPE_Inertia", [
            s("Pad", 4, 1, 0, 15, "", "Reserved, sent as 0."),
            s("InertiaXX", 16, 1, 0, 30000, "kg.m^2",
              "Roll moment of inertia (about the longitudinal axis x, forward)."),
            s("InertiaYY", 16, 1, 0, 30000, "kg.m^2",
              "Pitch moment of inertia (about the lateral axis y, left)."),
            s("InertiaZZ", 16, 1, 0, 30000, "kg.m^2",
              "Yaw moment of inertia (about the vertical axis z, up)."),
        ], "Moments of inertia of the loaded vehicle about axes through its centre of gravity, "
           "parallel to the ISO 8855 vehicle axes (state: HeightState)"),
    ]
    for k, chunk in enumerate(points):
        name = "VIPE_Occupancy" + ("" if k == 0 else str(k + 1))
        text = ("Estimated payload distribution over the allocation points"
                + (", the first six" if len(points) > 1 and k == 0 else "")
                + (", the points beyond the sixth" if k > 0 else ""))
        out.append((name, [point_mass(p, luggage) for p in chunk], text))
    out += [
        ("VIPE_Uncertainty", [
            s("SigmaVehicleMass", 12, 0.1, 0, 409.5, "kg", "One-sigma uncertainty of VehicleMass."),
            s("SigmaCogX", 13, 0.0001, 0, 0.8191, "m", "One-sigma uncertainty of CogX."),
            s("SigmaCogY", 13, 0.0001, 0, 0.8191, "m", "One-sigma uncertainty of CogY."),
            s("SigmaCogZ", 13, 0.0001, 0, 0.8191, "m", "One-sigma uncertainty of CogZ."),
        ], "One-sigma uncertainties of the mass and the centre of gravity; values above the "
           "maximum are sent as the maximum"),
        ("VIPE_UncertaintyInertia", [
            s("Pad", 4, 1, 0, 15, "", "Reserved, sent as 0."),
            s("SigmaInertiaXX", 16, 0.1, 0, 6553.5, "kg.m^2", "One-sigma uncertainty of InertiaXX."),
            s("SigmaInertiaYY", 16, 0.1, 0, 6553.5, "kg.m^2", "One-sigma uncertainty of InertiaYY."),
            s("SigmaInertiaZZ", 16, 0.1, 0, 6553.5, "kg.m^2", "One-sigma uncertainty of InertiaZZ."),
        ], "One-sigma uncertainties of the moments of inertia, in 0.1 kg.m^2; values above the "
           "maximum are sent as the maximum"),
    ]
    for k, chunk in enumerate(points):
        name = "VIPE_SeatSigma" + ("" if k == 0 else str(k + 1))
        sigs = [x for p in chunk for x in point_sigma(p, luggage)]
        out.append((name, sigs, "Occupied flag and one-sigma uncertainty of each point of "
                    + ("VIPE_Occupancy" + ("" if k == 0 else str(k + 1)))
                    + ", in the same order"))
    return [(n, ids[n], sigs, c) for (n, sigs, c) in out]


def dbc(vehicle, fd):
    p2 = not fd
    header_bits = 12 if p2 else 24
    length = 8 if p2 else 16
    title = {("ref", False): "inertiad outputs 2.0",
             ("ref", True): "inertiad outputs, CAN FD 2.0",
             ("mpv7", False): "inertiad outputs, mpv7 seven-seat MPV 2.0"}[(vehicle, fd)]
    msgs = messages(vehicle)
    lines = [f'VERSION "{title}"', "", "", "NS_ :"]
    lines += ["\t" + x for x in ["NS_DESC_", "CM_", "BA_DEF_", "BA_", "VAL_", "BA_DEF_DEF_",
                                 "SIG_VALTYPE_"]]
    lines += ["", "BS_:", "", "BU_: VIPE CHASSIS", "", ""]
    comments = []
    for name, mid, sigs, text in msgs:
        lines.append(f"BO_ {mid} {name}: {length} VIPE")
        if p2:
            lines.append(' SG_ Crc : 0|8@1+ (1,0) [0|255] "" CHASSIS')
            lines.append(' SG_ AliveCounter : 8|4@1+ (1,0) [0|15] "" CHASSIS')
            e2e = (f"E2E Profile 2: Crc (CRC-8H2F) in byte 0, AliveCounter in the low nibble of "
                   f"byte 1, DataIDList[c] = 0x{(mid % 16) * 16:02X} + c")
        else:
            lines.append(' SG_ Crc : 0|16@1+ (1,0) [0|65535] "" CHASSIS')
            lines.append(' SG_ AliveCounter : 16|8@1+ (1,0) [0|255] "" CHASSIS')
            e2e = (f"E2E Profile 5 over bytes 0-11 (the authentic PDU): Crc "
                   f"(CRC-16/CCITT-FALSE) in bytes 0-1, AliveCounter in byte 2, DataID = "
                   f"0x{mid:04X}. SecOC (optional, [can.output_secoc]) in bytes 12-15: "
                   f"SecOcFreshness, the freshness value's last 8 bits, then SecOcMac, the "
                   f"first 24 bits of AES-128-CMAC over the data ID 0x{mid:04X} (2 bytes, big "
                   f"endian), bytes 0-11 and the 48-bit freshness value (trip counter, 16 bits, "
                   f"then the update's number modulo 2^32), both big endian; 0 when SecOC "
                   f"is off")
        mine = [f'CM_ BO_ {mid} "{text} (0x{mid:03X}). {e2e}.";']
        bit = header_bits
        for (sname, bits, factor, lo, hi, unit, signed, scomment) in sigs:
            sign = "-" if signed else "+"
            if sname != "Pad":
                lines.append(f' SG_ {sname} : {bit}|{bits}@1{sign} ({factor:g},0) '
                             f'[{lo:g}|{hi:g}] "{unit}" CHASSIS')
                mine.append(f'CM_ SG_ {mid} {sname} "{scomment}";')
            bit += bits
        assert bit <= (length - 4 if fd else length) * 8, (name, bit)
        if fd:
            # SecOC's secured PDU after the 12-byte authentic PDU, most
            # significant bit first (cantools' apply_authenticator): big
            # endian signals whose start bit is the most significant one.
            lines.append(' SG_ SecOcFreshness : 103|8@0+ (1,0) [0|255] "" CHASSIS')
            lines.append(' SG_ SecOcMac : 111|24@0+ (1,0) [0|16777215] "" CHASSIS')
            mine.append(f'CM_ SG_ {mid} SecOcFreshness "SecOC: the last 8 bits of the '
                        f'freshness value (see the message comment); 0 when SecOC is off.";')
            mine.append(f'CM_ SG_ {mid} SecOcMac "SecOC: the first 24 bits of the '
                        f'authenticator (see the message comment); 0 when SecOC is off.";')
        lines.append("")
        comments += mine
        comments.append(f'CM_ SG_ {mid} Crc "E2E CRC over the rest of the frame and the data ID '
                        f'(see the message comment).";')
        comments.append(
            f'CM_ SG_ {mid} AliveCounter "E2E counter: the number of the update modulo '
            f'{16 if p2 else 256}, one more with every update of the broadcast grid '
            f'(estimator.update_period_s), the same in every VIPE_ message of one update. A jump '
            f'of n means that the frames of n - 1 updates were lost; a repeated value a repeated '
            f'frame.";')
    ids = ", ".join(f"{n} 0x{i:03X}" for n, i, _, _ in msgs)
    fd_text = (" on CAN FD: the messages and signals of inertiad.dbc, each a 16-byte CAN FD "
               "frame with bit rate switch (VFrameFormat StandardCAN_FD, CANFD_BRS 1), the "
               "header 3 bytes long and every data signal 12 bits later, bytes 12-15 SecOC's "
               "truncated freshness value and authenticator (0 when SecOC is off)" if fd else "")
    veh = " on the mpv7 seven-seat MPV (config/mpv7.toml)" if vehicle == "mpv7" else ""
    head = (f'CM_ "Outputs of inertiad, the vehicle inertial parameter estimator (VIPE){fd_text}'
            f'{veh}: estimates of the loaded vehicle, broadcast every update '
            f'(estimator.update_period_s, default 100 ms). Output contract 2.0: every message '
            f'is protected by AUTOSAR E2E Profile {"5" if fd else "2"} (see each message); '
            f'new in 2.0 are the E2E header, HeightState, FuelMass, VIPE_UncertaintyInertia '
            f'(inertia sigmas in 0.1 kg.m^2 instead of 10), VIPE_SeatSigma (per-point sigma '
            f'and occupied flag) and finer sigmas of the mass (0.1 kg) and the COG (0.1 mm). '
            f'IDs: {ids}. Out-of-range values are sent saturated at the signal\'s minimum or '
            f'maximum.";')
    lines.append("")
    lines.append(head)
    lines.append('CM_ BU_ VIPE "Vehicle inertial parameter estimator (inertiad).";')
    lines.append('CM_ BU_ CHASSIS "Chassis controllers that use the estimates.";')
    lines += comments
    lines.append('BA_DEF_ BO_ "GenMsgCycleTime" INT 0 65535;')
    if fd:
        lines.append('BA_DEF_ "BusType" STRING ;')
        lines.append('BA_DEF_ BO_ "VFrameFormat" ENUM "StandardCAN","ExtendedCAN","reserved",'
                     '"J1939PG","reserved","reserved","reserved","reserved","reserved",'
                     '"reserved","reserved","reserved","reserved","reserved","StandardCAN_FD",'
                     '"ExtendedCAN_FD";')
        lines.append('BA_DEF_ BO_ "CANFD_BRS" ENUM "0","1";')
    lines.append('BA_DEF_DEF_ "GenMsgCycleTime" 0;')
    if fd:
        lines.append('BA_DEF_DEF_ "BusType" "CAN FD";')
        lines.append('BA_DEF_DEF_ "VFrameFormat" "StandardCAN";')
        lines.append('BA_DEF_DEF_ "CANFD_BRS" "1";')
    for _, mid, _, _ in msgs:
        lines.append(f'BA_ "GenMsgCycleTime" BO_ {mid} 100;')
    if fd:
        lines.append('BA_ "BusType" "CAN FD";')
        for _, mid, _, _ in msgs:
            lines.append(f'BA_ "VFrameFormat" BO_ {mid} 14;')
    mass = msgs[0][1]
    lines.append(f"VAL_ {mass} EstimateState {STATES} ;")
    lines.append(f"VAL_ {mass} HeightState {STATES} ;")
    lines.append(f'VAL_ {mass} FuelMass 4095 "NotAvailable" ;')
    return "\n".join(lines) + "\n"


def main():
    for path, vehicle, fd in [("dbc/inertiad.dbc", "ref", False),
                              ("dbc/inertiad_fd.dbc", "ref", True),
                              ("dbc/mpv7_inertiad.dbc", "mpv7", False)]:
        with open(os.path.join(ROOT, path), "w", encoding="ascii") as f:
            f.write(dbc(vehicle, fd))


if __name__ == "__main__":
    main()
