"""The parameter protocol: MAVSDK reads and writes an int and a float, the
vehicle echoes every PARAM_SET (the new value to every link, the unchanged
one to the sender when refused), and the values survive a restart with the
same --params file."""

import struct
import time

from pymavlink.dialects.v20 import common as mavlink

from vehicle import mavsdk_system, run_async, start

REAL32, INT32 = mavlink.MAV_PARAM_TYPE_REAL32, mavlink.MAV_PARAM_TYPE_INT32


def name_of(m):
    return m.param_id if isinstance(m.param_id, str) else m.param_id.decode().rstrip("\0")


def int_bytewise(value):
    """An INT32 in PARAM_SET/PARAM_VALUE's float field, byte for byte."""
    return struct.unpack("<f", struct.pack("<i", value))[0]


def int_of(m):
    return struct.unpack("<i", struct.pack("<f", m.param_value))[0]


def param_set(link, v, name, value, kind):
    link.send(mavlink.MAVLink_param_set_message(v.system_id, 1, name.encode(), value, kind))


def wait_value(link, name, timeout=2.0):
    return link.wait("PARAM_VALUE", lambda m: name_of(m) == name, timeout=timeout)


def test_mavsdk_gets_and_sets_an_int_and_a_float(daemons, dirigible, tmp_path):
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.param import ParamAsync
    from mavsdk.plugins.param import ParamError

    v = start(daemons, dirigible, tmp_path, 33)

    async def body():
        async with mavsdk_system(v) as system:
            param = ParamAsync(system)
            assert await param.get_param_float("MIS_TAKEOFF_ALT") == 10.0
            assert await param.get_param_int("COM_DL_LOSS_T") == 10
            await param.set_param_float("MIS_TAKEOFF_ALT", 23.5)
            await param.set_param_int("COM_DL_LOSS_T", 42)
            assert await param.get_param_float("MIS_TAKEOFF_ALT") == 23.5
            assert await param.get_param_int("COM_DL_LOSS_T") == 42
            # The action plugin's takeoff altitude is that parameter.
            assert await ActionAsync(system).get_takeoff_altitude() == 23.5
            await ActionAsync(system).set_takeoff_altitude(31.0)
            assert await param.get_param_float("MIS_TAKEOFF_ALT") == 31.0

            # Refusals come back as errors, not as a changed value.
            outcomes = {}
            for what, call in (("int to a float param", param.set_param_int("MIS_TAKEOFF_ALT", 5)),
                               ("float to an int param", param.set_param_float("COM_DL_LOSS_T", 5.0)),
                               ("out of range", param.set_param_float("MIS_TAKEOFF_ALT", 900.0)),
                               ("unknown name", param.set_param_float("NO_SUCH_PARAM", 1.0))):
                t = time.monotonic()
                try:
                    await call
                    outcomes[what] = "accepted"
                except ParamError as e:
                    outcomes[what] = f"{e.result.name} after {time.monotonic() - t:.2f} s"
            print(f"refusals through MAVSDK: {outcomes}")
            assert all(o != "accepted" for o in outcomes.values()), outcomes
            assert await param.get_param_float("MIS_TAKEOFF_ALT") == 31.0
            assert await param.get_param_int("COM_DL_LOSS_T") == 42

            every = await param.get_all_params()
            names = {p.name for p in every.int_params} | {p.name for p in every.float_params}
            print(f"{len(every.int_params)} int and {len(every.float_params)} float parameters")
            assert {"MIS_TAKEOFF_ALT", "COM_DL_LOSS_T", "RTL_RETURN_ALT", "MPC_XY_CRUISE", "SYS_AUTOSTART"} <= names

    run_async(body())


def test_param_set_is_echoed_and_refusals_keep_the_value(daemons, dirigible, tmp_path):
    v = start(daemons, dirigible, tmp_path, 34)
    with v.api() as api, v.gcs() as gcs:
        api.heard_from()
        gcs.heard_from()

        # A float: the new value to the sender and to the other link.
        param_set(api, v, "MIS_TAKEOFF_ALT", 17.25, REAL32)
        echo = wait_value(api, "MIS_TAKEOFF_ALT")
        seen = wait_value(gcs, "MIS_TAKEOFF_ALT")
        print(f"echo {echo}; GCS saw {seen}")
        assert (echo.param_value, echo.param_type) == (17.25, REAL32)
        assert seen.param_value == 17.25
        assert echo.param_count > 30 and echo.param_index < echo.param_count

        # An int travels bytewise.
        param_set(api, v, "COM_DL_LOSS_T", int_bytewise(42), INT32)
        echo = wait_value(api, "COM_DL_LOSS_T")
        assert echo.param_type == INT32 and int_of(echo) == 42
        assert int_of(wait_value(gcs, "COM_DL_LOSS_T")) == 42

        # Wrong type, out of range: the unchanged value, to the sender only, and why.
        for name, value, kind, why in (("MIS_TAKEOFF_ALT", int_bytewise(3), INT32, "is REAL32, not INT32"),
                                       ("COM_DL_LOSS_T", 7.0, REAL32, "is INT32, not REAL32"),
                                       ("COM_DL_LOSS_T", int_bytewise(1), INT32, "outside"),
                                       ("MIS_TAKEOFF_ALT", float("nan"), REAL32, "not a finite")):
            param_set(api, v, name, value, kind)
            echo = wait_value(api, name)
            severity, text = api.wait_text(lambda t: t.startswith(name))
            print(f"{name} <- {value!r} ({kind}): echo {echo.param_value!r} type {echo.param_type}; {text!r}")
            if name == "MIS_TAKEOFF_ALT":
                assert (echo.param_value, echo.param_type) == (17.25, REAL32)
            else:
                assert echo.param_type == INT32 and int_of(echo) == 42
            assert why in text and severity == mavlink.MAV_SEVERITY_WARNING
        assert not [m for m in gcs.recv(0.3) if m.get_type() == "PARAM_VALUE"], "refusals went to the GCS link"

        # An unknown name: no PARAM_VALUE, a STATUSTEXT.
        param_set(api, v, "NO_SUCH_PARAM", 1.0, REAL32)
        _, text = api.wait_text(lambda t: "NO_SUCH_PARAM" in t)
        assert "unknown" in text

        # Reads by name and by index agree.
        api.send(mavlink.MAVLink_param_request_read_message(v.system_id, 1, b"MIS_TAKEOFF_ALT", -1))
        by_name = wait_value(api, "MIS_TAKEOFF_ALT")
        api.send(mavlink.MAVLink_param_request_read_message(v.system_id, 1, b"", by_name.param_index))
        by_index = api.wait("PARAM_VALUE", lambda m: m.param_index == by_name.param_index)
        assert name_of(by_index) == "MIS_TAKEOFF_ALT" and by_index.param_value == 17.25

        # The whole list: every index once.
        api.send(mavlink.MAVLink_param_request_list_message(v.system_id, 1))
        values = {}
        deadline = time.monotonic() + 10.0
        while len(values) < by_name.param_count and time.monotonic() < deadline:
            m = api.wait("PARAM_VALUE", timeout=2.0)
            values[m.param_index] = (name_of(m), m.param_count)
        assert sorted(values) == list(range(by_name.param_count))
        assert len({n for n, _ in values.values()}) == by_name.param_count
        print(f"PARAM_REQUEST_LIST: {len(values)} parameters")


def test_set_values_survive_a_restart(daemons, dirigible, tmp_path):
    from mavsdk.asyncio.plugins.param import ParamAsync

    params = tmp_path / "kept.params.toml"
    v = start(daemons, dirigible, tmp_path, 35, params=params)

    async def set_them():
        async with mavsdk_system(v) as system:
            param = ParamAsync(system)
            await param.set_param_float("MIS_TAKEOFF_ALT", 42.5)
            await param.set_param_int("COM_DL_LOSS_T", 77)

    run_async(set_them())
    v.daemon.stop()
    assert v.daemon.returncode == 0
    text = params.read_text()
    print(f"{params.name}:\n{text}")
    assert "MIS_TAKEOFF_ALT = 42.5" in text and "COM_DL_LOSS_T = 77" in text

    again = start(daemons, dirigible, tmp_path, 35, params=params)

    async def read_them():
        async with mavsdk_system(again) as system:
            param = ParamAsync(system)
            return await param.get_param_float("MIS_TAKEOFF_ALT"), await param.get_param_int("COM_DL_LOSS_T")

    assert run_async(read_them()) == (42.5, 77)
