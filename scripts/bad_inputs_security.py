"""Bad-input cases: code from data files, bounded YAML, the discovery folder, trusted caches. Loaded by make_bad_inputs.py.

Every decoy term file writes ``DECOY_RAN`` beside itself and exits when it runs: the corpus test then sees a
changed corpus and the wrong exit code.  The discovery cases are not here (a discovery needs several laps and
more than the corpus's 10 s; ``tests/diagnostics/test_discovered_file.py`` runs it end to end), nor is the file
swapped while it is read (``tests/test_params_code.py``).
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import py_compile

#: a term file that must never run
DECOY = '''import pathlib
pathlib.Path(__file__).with_name("DECOY_RAN").write_text("the decoy ran")
raise SystemExit("the decoy term file ran")
'''

NO_HASH = "names Python code with no recorded sha256"
BOMB = "the YAML's aliases (*name) stand for more than 10000 values (an alias bomb?)"


def laughs(levels: int = 9, indent: str = "  ") -> str:
    """A mapping of anchors a0..a{levels-1}, each a list of ten aliases of the one before (10^levels values)."""
    lines = [f'{indent}a0: &a0 "lol"']
    lines += [f"{indent}a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]" for i in range(1, levels)]
    return "\n".join(lines) + "\n"


def _with_bomb(text: str, key: str, levels: int = 9) -> str:
    """``text`` (YAML) with the anchors first and the first ``key:`` line's value the largest alias."""
    lines = text.splitlines()
    i = next(n for n, ln in enumerate(lines) if ln.lstrip().startswith(f"{key}:"))
    lines[i] = lines[i][:lines[i].index(f"{key}:") + len(key) + 1] + f" *a{levels - 1}"
    return "_laughs:\n" + laughs(levels) + "\n".join(lines) + "\n"


def cases(corpus) -> list:
    """(Case, setup) pairs; corpus is make_bad_inputs (corpus.Case, corpus._text, ...)."""
    Case, text = corpus.Case, corpus._text
    #: the corpus's term without its side effect (the corpus must not change when it runs)
    side_effect = 'pathlib.Path(__file__).with_name("ran.txt").write_text("the term file ran")\n'
    quiet_term = corpus.TERMS_OK.replace(side_effect, "")
    if quiet_term == corpus.TERMS_OK:
        raise RuntimeError("make_bad_inputs.TERMS_OK changed: update how bad_inputs_security.py quietens it")

    def variant(folder, change):
        """``folder/p.yaml``: the corpus's valid parameter file changed by ``change`` (any folder below a case's)."""
        root = next(p for p in folder.parents if (p / "base" / "good.yaml").is_file())
        doc = corpus.yaml.safe_load((root / "base" / "good.yaml").read_text(encoding="utf-8"))
        change(doc)
        text(folder, "p.yaml", corpus.yaml.safe_dump(doc, sort_keys=False))
    S, G = "{base}/short.csv", "{base}/good.yaml"
    out: list = []

    def add(case, setup=None):
        out.append((case, setup))

    def sub_params(d, change):
        """``d/sub/p.yaml`` (the base file changed by ``change``), a decoy beside it and one in ``d``."""
        (d / "sub").mkdir()
        text(d, "evil_terms.py", DECOY)
        text(d / "sub", "evil_terms.py", DECOY)
        variant(d / "sub", change)

    def user_term(d, source, sha=None, folder="sub"):
        def change(doc):
            doc["model"]["terms"].append("kerb_heat")
            entry = {"name": "kerb_heat", "source": source}
            if sha is not False:
                entry["sha256"] = sha or hashlib.sha256(DECOY.encode()).hexdigest()
            doc["model"]["effects"] = [entry]
        sub_params(d, change)

    # --- code named by a parameter file
    code_name = lambda block: lambda d, ctx: sub_params(d, lambda doc: doc["model"][block].append(  # noqa: E731
        "evil_terms.py:KerbHeat"))
    P = "{d}/sub/p.yaml"
    add(Case("sec_model_terms_code", "security", ["simulate", S, "--params", P], 2, NO_HASH), code_name("terms"))
    add(Case("sec_model_terms_code_trusted", "security", ["simulate", S, "--params", P, "--trust-terms"], 2,
             NO_HASH), code_name("terms"))
    add(Case("sec_model_sensors_code_race", "security", ["race", "--params", P, "--laps", "2", "-o", "{d}/out",
                                                          "--trust-terms"], 2, NO_HASH), code_name("sensors"))
    add(Case("sec_model_terms_code_report", "security", ["report", S, "--params", P, "-o", "{d}/r.html"], 2, NO_HASH),
        code_name("terms"))
    add(Case("sec_model_terms_code_export", "security", ["export", P, "--casadi", "{d}/m.casadi", "--trust-terms"],
             2, NO_HASH), code_name("terms"))
    add(Case("sec_term_dotdot", "security", ["simulate", S, "--params", P, "--trust-terms"], 2,
             "leaves the parameter file's folder (it has '..')"),
        lambda d, ctx: user_term(d, "../evil_terms.py:KerbHeat"))
    add(Case("sec_term_absolute", "security", ["simulate", S, "--params", P, "--trust-terms"], 2,
             "is an absolute path; a parameter file loads terms only from its own folder or below"),
        lambda d, ctx: user_term(d, f"{d / 'evil_terms.py'}:KerbHeat"))
    add(Case("sec_term_symlink_out", "security", ["simulate", S, "--params", P, "--trust-terms"], 2,
             "outside the parameter file's folder"),
        lambda d, ctx: (user_term(d, "up/evil_terms.py:KerbHeat"), os.symlink(d, d / "sub" / "up")))
    add(Case("sec_term_no_hash_trusted", "security", ["simulate", S, "--params", P, "--trust-terms"], 2,
             "has no sha256 of its file"), lambda d, ctx: user_term(d, "evil_terms.py:KerbHeat", sha=False))
    add(Case("sec_term_untrusted_beside", "security", ["simulate", S, "--params", P], 2,
             "is Python code in evil_terms.py:KerbHeat"), lambda d, ctx: user_term(d, "evil_terms.py:KerbHeat"))

    def planted_pyc(d, ctx):
        """A trusted, quiet term beside the parameter file, and the decoy as its unchecked-hash .pyc."""
        (d / "sub").mkdir()
        text(d / "sub", "my_terms.py", quiet_term)
        text(d, "decoy_src.py", DECOY)
        pyc = importlib.util.cache_from_source(str(d / "sub" / "my_terms.py"))
        py_compile.compile(str(d / "decoy_src.py"), cfile=pyc, doraise=True,
                           invalidation_mode=py_compile.PycInvalidationMode.UNCHECKED_HASH)

        def change(doc):
            doc["model"]["terms"].append("kerb_heat")
            doc["model"]["effects"] = [{"name": "kerb_heat", "source": "my_terms.py:KerbHeat",
                                        "sha256": hashlib.sha256(quiet_term.encode()).hexdigest()}]
            for block in doc["corners"].values():
                block["parameters"]["k_kerb"] = {"value": 0.0, "unit": "m s^-1"}
        variant(d / "sub", change)

    # the term loads (the parameter file is valid), then the missing recording is refused: the .pyc never ran
    add(Case("sec_planted_pyc", "security", ["simulate", "{d}/none.csv", "--params", P, "--trust-terms"], 2,
             "none.csv"), planted_pyc)

    # --- compiled kernels in a cache others can write
    def open_cache(d, ctx):
        (d / "cache" / "kernels").mkdir(parents=True)
        (d / "cache" / "kernels").chmod(0o777)

    add(Case("sec_kernel_cache_world_writable", "security", ["simulate", S, "--params", G], 2,
             "kernels is writable by its group and others (mode drwxrwxrwx), who could change the code tyrefit runs",
             env={"TYREFIT_CACHE": "{d}/cache"}), open_cache)

    # --- Dask over TLS
    pems = lambda d, ctx: [text(d, f"{n}.pem", "-----BEGIN CERTIFICATE-----\n") for n in ("ca", "me")]  # noqa: E731
    tls = ["--tls-ca", "{d}/ca.pem", "--tls-cert", "{d}/me.pem"]
    add(Case("sec_tls_without_scheduler", "security", ["batch", S, "-o", "{d}/out", *tls], 2,
             "--tls-ca/--tls-cert/--tls-key are for a --scheduler tls://HOST:PORT"), pems)
    add(Case("sec_tls_with_tcp_scheduler", "security", ["batch", S, "-o", "{d}/out", "--scheduler",
                                                        "tcp://127.0.0.1:9", *tls], 2,
             "with TLS certificates give the scheduler's tls:// address"), pems)
    add(Case("sec_tls_scheduler_without_certificates", "security", ["batch", S, "-o", "{d}/out", "--scheduler",
                                                                    "tls://127.0.0.1:9"], 2,
             "a TLS scheduler needs certificates: give --tls-ca, --tls-cert and --tls-key"))
    add(Case("sec_tls_missing_key", "security", ["strategy", "--params", G, "--race-laps", "5", "-o", "{d}/out",
                                                 "--scheduler", "tls://127.0.0.1:9", *tls, "--tls-key",
                                                 "{d}/none.key"], 2, "--tls-key"), pems)
    add(Case("sec_tls_strategy_local", "security", ["strategy", "--params", G, "--race-laps", "5", "-o", "{d}/out",
                                                    *tls], 2, "a local cluster listens on this machine only"), pems)

    # --- bounded YAML
    from tyrefit.vehicle import sample_car_path

    car = sample_car_path().read_text(encoding="utf-8")
    for key in ("mass", "front"):
        add(Case(f"yaml_car_{key}_bomb", "yaml", ["fit", S, "--car", "{d}/car.yaml", "-o", "{d}/out.yaml"], 2, BOMB),
            lambda d, ctx, key=key: text(d, "car.yaml", _with_bomb(car, key)))
    good = (lambda d: (d.parent / "base" / "good.yaml").read_text(encoding="utf-8"))
    add(Case("yaml_params_model_version_bomb", "yaml", ["simulate", S, "--params", "{d}/p.yaml"], 2, BOMB),
        lambda d, ctx: text(d, "p.yaml", _with_bomb(good(d), "version")))
    add(Case("yaml_map_bomb", "yaml", ["inspect", S, "--map", "{d}/m.yaml"], 2, BOMB),
        lambda d, ctx: text(d, "m.yaml", _with_bomb("channels:\n  speed: {column: speed, unit: m/s}\n", "speed")))
    compound = "name: x\ngrip: {window_C: [80, 95]}\nwear: {w_p1: 0.05}\n"
    add(Case("yaml_compound_bomb", "yaml", ["race", "--params", G, "--compound", "{d}/c.yaml", "-o", "{d}/out"], 2,
             BOMB), lambda d, ctx: text(d, "c.yaml", _with_bomb(compound, "name")))
    add(Case("yaml_params_deep", "yaml", ["simulate", S, "--params", "{d}/p.yaml"], 2,
             "the YAML nests mappings and lists more than 32 deep"),
        lambda d, ctx: text(d, "p.yaml", "model: " + "[" * 100 + "]" * 100 + "\n"))
    add(Case("yaml_car_alias_loop", "yaml", ["fit", S, "--car", "{d}/car.yaml", "-o", "{d}/out.yaml"], 2,
             "is inside the value it names (a loop)"),
        lambda d, ctx: text(d, "car.yaml", "schema: &s {name: tyrefit.car, version: 1, self: *s}\n"))
    add(Case("yaml_params_too_many_values", "yaml", ["simulate", S, "--params", "{d}/p.yaml"], 2,
             "the YAML holds more than 200000 values"),
        lambda d, ctx: text(d, "p.yaml", "x: [" + "0," * 250_000 + "0]\n"))
    add(Case("yaml_params_oversized", "yaml", ["simulate", S, "--params", "{d}/p.yaml"], 2,
             "files of more than 1 MiB are refused"),
        lambda d, ctx: text(d, "p.yaml", "# padding\n" * 120_000))
    return out
