"""Provenance: the CPU a record was computed on is named, with the features that steer float kernels."""

from __future__ import annotations

from uavbench.bench.results.provenance import cpu_description, package_versions


def test_the_cpu_is_named_with_the_kernel_relevant_features_it_has(tmp_path):
    info = tmp_path / "cpuinfo"
    info.write_text("processor\t: 0\nmodel name\t: AMD EPYC 7B13 64-Core Processor\n"
                    "flags\t\t: fpu sse2 avx avx2 fma bmi2\n\nprocessor\t: 1\nmodel name\t: other\n")
    assert cpu_description(str(info)) == "AMD EPYC 7B13 64-Core Processor [avx2 fma]"
    other = tmp_path / "cpuinfo-icelake"
    other.write_text("model name : Intel(R) Xeon(R)   Processor @ 2.80GHz\n"
                     "flags : avx2 fma avx512f avx512vbmi avx512_vnni avx512_vbmi2\n")
    assert cpu_description(str(other)) == "Intel(R) Xeon(R) Processor @ 2.80GHz [avx2 fma avx512f avx512vbmi avx512_vnni]"


def test_an_unreadable_cpuinfo_gives_an_empty_name_not_an_error(tmp_path):
    assert cpu_description(str(tmp_path / "missing")) == ""


def test_records_carry_the_cpu_where_the_machine_says_what_it_is():
    versions = package_versions()
    if cpu_description():
        assert versions["cpu"] == cpu_description()
    else:
        assert "cpu" not in versions
