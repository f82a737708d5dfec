#!/usr/bin/python3
"""Independent client for the protocol tests (pymodbus 3.0).

usage: read_registers.py PORT
Reads the whole register map with function 03 and 04, writes the PLC heartbeat
(register 69) with 06 and the travel speed + expected spacing (67..68) with 16,
reads an illegal address, and prints one `key: values` line per result.
"""
import sys

from pymodbus.client import ModbusTcpClient


def main() -> int:
    port = int(sys.argv[1])
    client = ModbusTcpClient("127.0.0.1", port=port, timeout=3)
    if not client.connect():
        print("error: connect failed")
        return 2
    try:
        rr = client.read_holding_registers(0, 70, slave=1)
        if rr.isError():
            print("error: read holding", rr)
            return 3
        print("holding:", " ".join(str(v) for v in rr.registers))
        ri = client.read_input_registers(0, 70, slave=1)
        if ri.isError():
            print("error: read input", ri)
            return 3
        print("input:", " ".join(str(v) for v in ri.registers))
        wr = client.write_register(69, 4242, slave=1)
        print("write06:", "error" if wr.isError() else "ok")
        wm = client.write_registers(67, [321, 2500], slave=1)
        print("write16:", "error" if wm.isError() else "ok")
        bad = client.read_holding_registers(71, 1, slave=1)  # one past the map (version 2: 0..70)
        print("exception:", getattr(bad, "exception_code", "none"))
        badv = client.write_register(64, 7, slave=1)
        print("exception_value:", getattr(badv, "exception_code", "none"))
    finally:
        client.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
