"""Tests of corrugation.pipeline.ingest.formats: the --format registry and detection."""

import pytest

from corrugation.pipeline.ingest import formats

KINDS = ("weather", "traffic", "photos")

#: Every file of ../shared/data/README.md a reader is for, by the README's section:
#: the JMA obsdl downloads (whatever elements they carry: a reader, not the sniffer,
#: says which it can use), the scraped JMA daily tables, Sukayu, GHCN and I-94.
OBSDL = ("standard.csv", "multi-stn.csv", "discontinuous.csv", "daily.csv", "month.csv",
         "han-jun.csv", "split-date.csv", "web-format.csv", "with-pref.csv",
         "asahikawa-temp-snow.csv", "wind.csv", "sunshine-data-sapporo.csv",
         "sunshine-data-asahikawa.csv", "sunshine-data-tokyo.csv")
ETRN = ("上川地方幌加内2020_1.csv", "上川地方旭川2020_1.csv", "後志地方倶知安2020_1.csv",
        "石狩地方札幌2020_1.csv", "石狩地方江別2020_1.csv")
REAL_FILES = (
    [(f"weather/jma_obsdl/{name}", "weather", "jma-obsdl") for name in OBSDL]
    + [(f"weather/jma_etrn_scraped/{name}", "weather", "jma-etrn") for name in ETRN]
    + [("weather/jma_sukayu/sukayu_historical_obs_daily.csv", "weather", "sukayu"),
       ("weather/ghcn_daily/USW00014922_MSP_2014_long.csv", "weather", "ghcn-long"),
       ("traffic/Metro_Interstate_Traffic_Volume.csv", "traffic", "uci-hourly")])


@pytest.mark.parametrize("kind", KINDS)
def test_formats_for_lists_one_kind_in_registry_order(kind):
    """formats_for(kind) is the registry's entries of that kind, in its order."""
    chosen = formats.formats_for(kind)
    assert chosen and all(f.kind == kind for f in chosen)
    assert chosen == [f for f in formats.FORMATS if f.kind == kind]
    assert len({f.name for f in chosen}) == len(chosen), "a --format name given twice"


def test_formats_for_an_unknown_kind_is_empty():
    """A kind nobody reads has no formats (and detection finds nothing)."""
    assert formats.formats_for("radar") == []
    assert formats.detect_format("radar", __file__) is None


@pytest.mark.parametrize("entry", formats.FORMATS, ids=lambda f: f"{f.kind}:{f.name}")
def test_every_entry_names_a_reader_and_a_sniffer_that_exist(entry):
    """Each registry entry's module has its reader and sniffer (no typo waits for a user)."""
    assert callable(entry._function(entry.reader))
    assert callable(entry._function(entry.sniffer))


@pytest.mark.parametrize("entry", formats.FORMATS, ids=lambda f: f"{f.kind}:{f.name}")
def test_find_format_returns_each_entry(entry):
    """find_format(kind, name) is that entry."""
    assert formats.find_format(entry.kind, entry.name) is entry


@pytest.mark.parametrize("kind, name", [
    ("weather", "jma"), ("weather", "JMA-OBSDL"), ("weather", "uci-hourly"),
    ("traffic", "ghcn-dly"), ("photos", "canonical"), ("weather", ""),
])
def test_find_format_refuses_unknown_names_listing_the_choices(kind, name):
    """An unknown name, or another kind's, is a ValueError naming it and the choices."""
    with pytest.raises(ValueError) as refused:
        formats.find_format(kind, name)
    message = str(refused.value)
    assert repr(name) in message and kind in message and "\n" not in message
    assert all(f.name in message for f in formats.formats_for(kind))


@pytest.mark.parametrize("relative, kind, format_name", REAL_FILES,
                         ids=[r[0] for r in REAL_FILES])
def test_real_files_are_detected(shared_data, relative, kind, format_name):
    """Every shared file is recognised as its format without --format."""
    found = formats.detect_format(kind, shared_data / relative)
    assert found is not None and found.name == format_name


@pytest.mark.parametrize("relative, kind", [
    ("weather/jma_obsdl/ame_master_20210707.csv", "weather"),
    ("weather/jma_obsdl/DESCRIPTION_ramedas.txt", "weather"),
    ("weather/jma_sukayu/Citation_and_License.md", "weather"),
    ("validation/wheel-rig-speed-series.csv", "weather"),
    ("validation/wheel-rig-speed-series.csv", "traffic"),
    ("images/textures/brick.png", "weather"),
    ("traffic/Metro_Interstate_Traffic_Volume.csv", "weather"),
    ("weather/ghcn_daily/USW00014922_MSP_2014_long.csv", "traffic"),
])
def test_real_files_of_no_format_are_not_detected(shared_data, relative, kind):
    """A station list, a licence, rig figures, an image, or a file of the other
    kind matches no format of the kind asked."""
    assert formats.detect_format(kind, shared_data / relative) is None


@pytest.mark.parametrize("content", [
    b"", b"\n\n\n", b"hello world\n", b"a,b,c\n1,2,3\n", b"\x89PNG\r\n\x1a\n\x00\x00",
    b"\xff\xfe\x00\x00garbage", "observed,temp\n2026-01-01,x\n".encode("utf-16"),
])
@pytest.mark.parametrize("kind", ("weather", "traffic"))
def test_files_that_match_nothing(tmp_path, kind, content):
    """Empty, text, other CSV, binary and undecodable files: no format, no error."""
    path = tmp_path / "input.csv"
    path.write_bytes(content)
    assert formats.detect_format(kind, path) is None


@pytest.mark.parametrize("kind", ("weather", "traffic"))
def test_missing_paths_and_folders_match_nothing(tmp_path, kind):
    """A path that is not there, or a folder, is no weather or traffic file."""
    assert formats.detect_format(kind, tmp_path / "absent.csv") is None
    assert formats.detect_format(kind, tmp_path) is None


@pytest.mark.parametrize("name, found", [("cam/0001.jpg", "frames"), ("a/b/c.PNG", "frames"),
                                         ("notes.txt", None)])
def test_photos_are_a_folder_of_frames(tmp_path, name, found):
    """A folder with a JPEG or PNG anywhere under it is ``frames``; one without
    images, or a single file, is not."""
    (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
    (tmp_path / name).write_bytes(b"")
    detected = formats.detect_format("photos", tmp_path)
    assert (detected.name if detected else None) == found
    assert formats.detect_format("photos", tmp_path / name) is None
