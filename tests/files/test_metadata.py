"""Every dataset of every file kind says what it holds: a long_name, units (``1`` where
dimensionless) on every number, flag_values with flag_meanings on categorical ones; every
group opens in xarray without phony dimensions; and a map's to_xarray() is its file as
xarray opens it.

(From the third new-user review, item 9: only ``tle`` had units, the axes' long_name was
their bare name, ``kind``, ``n``, ``p`` … ``s`` had none, to_xarray() differed from the
file, and trajectory groups opened only with ``phony_dim_0``.)"""

import warnings

import h5py
import numpy as np
import pytest

SHORT = ["--transient", "200", "--record", "64"]
#: One small file of each kind, and the commands that write them.
FILES = {
    "trajectory": ["trajectory", "--omega", "1.5", "--F", "0.1", "--eps", "0.25", *SHORT],
    "orbit": ["orbit", "--omega", "2", "--F", "0.1", "--eps", "0.25", "--n", "1"],
    "sweep": ["sweep", "--param", "omega", "--start", "1.6", "--stop", "2.2", "--num", "12",
              "--F", "0.13", *SHORT],
    "map": ["map", "--x", "omega:1.8:2.0:5", "--y", "F:0.125:0.135:3", "--ics", "2",
            "--curves", *SHORT],
    "basin": ["map", "--x", "x0:-1:1:4", "--y", "v0:-1:1:4", *SHORT],
    "basins": ["basins", "--param", "F", "--start", "0.1", "--stop", "0.12", "--num", "2",
               "--x0", "-1:1:3", "--v0", "-1:1:3", *SHORT],
    "tables": ["tables"],
}


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("kinds")
    from taichi_gear_cli.main import main

    paths = {}
    for name, args in FILES.items():
        paths[name] = folder / f"{name}.h5"
        assert main([*args, "--out", str(paths[name])]) == 0, name
    return paths


def _datasets(path):
    found = []
    with h5py.File(path, "r") as f:
        f.visititems(lambda name, obj: found.append((name, dict(obj.attrs), obj.dtype.kind))
                     if isinstance(obj, h5py.Dataset) else None)
    return found


@pytest.mark.parametrize("kind", sorted(FILES))
def test_every_dataset_says_what_it_holds_and_in_what_units(kind, files):
    datasets = _datasets(files[kind])
    assert len(datasets) > 3
    for name, attrs, dtype_kind in datasets:
        assert isinstance(attrs.get("long_name"), str) and attrs["long_name"], (kind, name)
        assert attrs["long_name"] != name.rsplit("/", 1)[-1] or name in ("t",), (kind, name)
        if dtype_kind not in "OSU":  # numbers; text has no units
            assert isinstance(attrs.get("units"), str), (kind, name)
        if "flag_values" in attrs or "flag_meanings" in attrs and "flag_masks" not in attrs:
            assert len(attrs["flag_meanings"].split()) == len(attrs["flag_values"]), (kind, name)


def test_the_codes_and_kinds_are_categorical_and_the_axes_named_in_words(files):
    with h5py.File(files["map"], "r") as f:
        assert f["omega"].attrs["long_name"].startswith("meshing frequency")
        assert f["F"].attrs["units"] == "1" and f["ic"].attrs["units"] == "1"
        assert f["kind"].attrs["long_name"] == "kind of motion"
        assert f["kind"].attrs["flag_meanings"].split()[:2] == ["periodic", "chaos"]
        assert "x = Ds" in f["p"].attrs["long_name"] and "x = -Dd" in f["s"].attrs["long_name"]
        assert f["n"].attrs["units"] == "mesh period"
        assert list(f["code"].attrs["flag_values"]) == list(range(f["code_table"].size))
    with h5py.File(files["trajectory"], "r") as f:
        assert f["history/state"].attrs["flag_meanings"].split()[0] == "double-tooth_drive-side"


@pytest.mark.parametrize("kind", ["trajectory", "sweep", "map", "basin", "orbit"])
def test_every_group_opens_in_xarray_with_named_dimensions(kind, files):
    xr = pytest.importorskip("xarray")
    groups = [None]
    with h5py.File(files[kind], "r") as f:
        f.visititems(lambda name, obj: groups.append(name) if isinstance(obj, h5py.Group)
                     and any(isinstance(v, h5py.Dataset) for v in obj.values()) else None)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # h5netcdf warns where it makes phony dimensions
        for group in groups:
            data = xr.open_dataset(files[kind], group=group, engine="h5netcdf")
            assert not [d for d in data.sizes if str(d).startswith("phony")], (kind, group)
    history = xr.open_dataset(files["trajectory"], group="history", engine="h5netcdf")
    assert history["Fm"].dims == ("t",) and "t" in history.coords


@pytest.mark.parametrize("kind", ["map", "basin"])
def test_a_maps_to_xarray_is_its_file_as_xarray_opens_it(kind, files):
    xr = pytest.importorskip("xarray")
    from taichi_gear.jobs.maps import MapResult

    mine = MapResult.load(files[kind]).to_xarray()
    theirs = xr.open_dataset(files[kind], engine="h5netcdf")
    assert mine.drop_vars(["floquet_re", "floquet_im"]).identical(theirs)
    assert mine["code"].dtype == np.int16 and mine["n"].dtype == np.int16
    assert "code_index" in mine.coords and mine["code_table"].dims == ("code_index",)
    floquet = xr.open_dataset(files[kind], engine="h5netcdf", group="floquet")
    np.testing.assert_array_equal(mine["floquet_re"].values, floquet["re"].values)
