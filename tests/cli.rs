//! The `softshear` command: config files and flags, help texts, exit codes.

use std::path::Path;
use std::process::{Command, Output};

use softshear::RunConfig;
use test_support::scratch_dir;

fn exe() -> Command {
    Command::new(env!("CARGO_BIN_EXE_softshear"))
}

fn ok(out: Output) -> String {
    assert!(
        out.status.success(),
        "exit {}\nstdout:\n{}\nstderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn failed(out: Output) -> String {
    assert!(!out.status.success(), "expected a failure");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn states(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<_> = std::fs::read_dir(dir.join("states"))
        .unwrap()
        .map(|e| {
            let p = e.unwrap().path();
            (
                p.file_name().unwrap().to_string_lossy().into_owned(),
                std::fs::read(&p).unwrap(),
            )
        })
        .collect();
    v.sort();
    v
}

#[test]
fn config_json_fed_back_reproduces_the_run_bit_for_bit() {
    let d = scratch_dir("feedback");
    let a = d.join("a");
    ok(exe()
        .args(["run", "-n", "300", "--gamma-max", "0.0015", "--mu", "0.3"])
        .args(["--seed", "4", "--threads", "2", "-o"])
        .arg(&a)
        .output()
        .unwrap());
    let b = d.join("b");
    ok(exe()
        .args(["run", "--threads", "1", "--config"])
        .arg(a.join("config.json"))
        .arg("-o")
        .arg(&b)
        .output()
        .unwrap());
    assert_eq!(
        std::fs::read(a.join("config.json")).unwrap(),
        std::fs::read(b.join("config.json")).unwrap()
    );
    let (sa, sb) = (states(&a), states(&b));
    assert_eq!(sa.len(), 4);
    assert!(sa == sb, "the states differ");
    assert!(b.join("report.md").exists());
}

#[test]
fn flags_override_the_file_and_the_rest_of_the_file_holds() {
    let d = scratch_dir("override");
    let file = d.join("run.toml");
    std::fs::write(
        &file,
        "[packing]\nn = 250\nseed = 9\n[contact]\nmu = 0.3\nkt_ratio = 0.25\n\
         [shear]\ngamma_max = 0.0005\n",
    )
    .unwrap();
    let out = d.join("run");
    ok(exe()
        .args(["run", "--mu", "0.4", "--tolerance", "1e-7", "--config"])
        .arg(&file)
        .arg("-o")
        .arg(&out)
        .output()
        .unwrap());
    let c = RunConfig::from_file(out.join("config.json")).unwrap();
    let mut expect = RunConfig::default();
    expect.packing.n = 250;
    expect.packing.seed = 9;
    expect.contact.mu = 0.4;
    expect.contact.kt_ratio = 0.25;
    expect.shear.gamma_max = 0.0005;
    expect.relaxer.set_tolerance(1e-7);
    assert_eq!(c, expect);
}

#[test]
fn unknown_keys_and_wrong_types_in_a_config_file_are_named() {
    let d = scratch_dir("badconfig");
    let file = d.join("run.toml");
    std::fs::write(&file, "[contact]\nmu = 0.3\nfriction = 2\n").unwrap();
    let e = failed(exe().args(["run", "--config"]).arg(&file).output().unwrap());
    assert!(
        e.contains("run.toml") && e.contains("unknown field `friction`"),
        "{e}"
    );
    std::fs::write(&file, "[packing]\nn = \"lots\"\n").unwrap();
    let e = failed(exe().args(["run", "--config"]).arg(&file).output().unwrap());
    assert!(e.contains("run.toml") && e.contains("n"), "{e}");
    let json = d.join("run.json");
    std::fs::write(&json, "{\"shear\": {\"gamma_maxx\": 0.1}}").unwrap();
    let e = failed(exe().args(["run", "--config"]).arg(&json).output().unwrap());
    assert!(e.contains("gamma_maxx"), "{e}");
    let e = failed(exe().args(["run", "--relaxer", "newton"]).output().unwrap());
    assert!(e.contains("fire") && e.contains("damped"), "{e}");
}

#[test]
fn help_lists_every_option_with_its_default() {
    let run = ok(exe().args(["run", "--help"]).output().unwrap());
    let d = RunConfig::default();
    for (flag, default) in [
        ("--seed", d.packing.seed.to_string()),
        ("--mu", d.contact.mu.to_string()),
        ("--kt-ratio", d.contact.kt_ratio.to_string()),
        ("--damping", d.contact.gamma_n.to_string()),
        ("--target-overlap", d.compression.target_overlap.to_string()),
        ("--gamma-max", d.shear.gamma_max.to_string()),
        ("--dgamma", d.shear.dgamma.to_string()),
        ("--tolerance", d.relaxer.tolerance().to_string()),
        ("--relaxer", "fire".into()),
        ("--fire-inertia", "stiffness".into()),
        ("--spring-loading", "affine".into()),
        ("--on-unjam", "stop".into()),
        ("--threads", "0".into()),
    ] {
        let at = run
            .find(&format!("{flag} <"))
            .unwrap_or_else(|| panic!("{flag}\n{run}"));
        let tail = &run[at..];
        let end = tail[2..].find("\n  -").map_or(tail.len(), |e| e + 2);
        assert!(
            tail[..end].contains(&format!("[default: {default}]")),
            "{flag} shows default {default}:\n{}",
            &tail[..end]
        );
    }
    for flag in [
        "--config",
        "-n",
        "--paper",
        "--preset",
        "paper-match",
        "--protocol",
        "simple-shear",
        "--mu-compression",
        "relaxation-only",
        "continue",
        "--out",
        "--analyse-only",
    ] {
        assert!(run.contains(flag), "{flag}");
    }
    let slurm = ok(exe().args(["sweep", "slurm", "--help"]).output().unwrap());
    for flag in [
        "--max-parallel",
        "--time",
        "--cpus-per-task",
        "--mem",
        "--partition",
        "--submit",
        "--unfinished",
        "--exe",
    ] {
        assert!(slurm.contains(flag), "{flag}");
    }
    assert!(slurm.contains("[default: 2]"));
    let local = ok(exe().args(["sweep", "local", "--help"]).output().unwrap());
    assert!(local.contains("-j, --jobs") && local.contains("[default: 1]"));
    let top = ok(exe().arg("--help").output().unwrap());
    assert!(top.contains("run") && top.contains("sweep"));
}

#[test]
fn no_flags_give_the_default_configuration() {
    let d = scratch_dir("defaults");
    let out = d.join("run");
    // γ_max = 0: the compressed state only; every other field default but n.
    ok(exe()
        .args(["run", "-n", "200", "--gamma-max", "0", "-o"])
        .arg(&out)
        .output()
        .unwrap());
    let c = RunConfig::from_file(out.join("config.json")).unwrap();
    let mut expect = RunConfig::default();
    expect.packing.n = 200;
    expect.shear.gamma_max = 0.0;
    assert_eq!(c, expect);
    // The same flags, each given as its default, change nothing.
    let out2 = d.join("run2");
    let t = expect.relaxer.tolerance().to_string();
    ok(exe()
        .args([
            "run",
            "-n",
            "200",
            "--gamma-max",
            "0",
            "--mu",
            "0.5",
            "--kt-ratio",
            "0.5",
        ])
        .args([
            "--relaxer",
            "fire",
            "--fire-inertia",
            "stiffness",
            "--tolerance",
            &t,
        ])
        .arg("-o")
        .arg(&out2)
        .output()
        .unwrap());
    assert_eq!(
        RunConfig::from_file(out2.join("config.json")).unwrap(),
        expect
    );
}

#[test]
fn the_protocol_knobs_and_the_preset_reach_the_configuration() {
    let d = scratch_dir("knobs");
    let out = d.join("run");
    // -n after the preset wins: flags override the preset.
    ok(exe()
        .args([
            "run",
            "--preset",
            "paper-match",
            "-n",
            "150",
            "--gamma-max",
            "0",
        ])
        .args(["--mu-compression", "0", "--on-unjam", "continue", "-o"])
        .arg(&out)
        .output()
        .unwrap());
    let c = RunConfig::from_file(out.join("config.json")).unwrap();
    let mut expect = softshear::RunConfig::paper_match();
    expect.packing.n = 150;
    expect.shear.gamma_max = 0.0;
    expect.compression.mu = Some(0.0);
    expect.shear.on_unjam = softshear::OnUnjam::Continue;
    assert_eq!(c, expect);
    assert_eq!(
        c.shear.spring_loading,
        softshear::SpringLoading::RelaxationOnly
    );
    let e = failed(
        exe()
            .args(["run", "--spring-loading", "sideways", "-o"])
            .arg(d.join("bad"))
            .output()
            .unwrap(),
    );
    assert!(e.contains("affine") && e.contains("relaxation-only"), "{e}");
}

#[test]
fn the_contact_law_flags_reach_the_configuration() {
    let d = scratch_dir("laws");
    let out = d.join("run");
    ok(exe()
        .args(["run", "-n", "150", "--gamma-max", "0"])
        .args(["--law", "hertz-mindlin", "--rolling", "0.25,0.05"])
        .args(["--compress-without-rolling", "-o"])
        .arg(&out)
        .output()
        .unwrap());
    let c = RunConfig::from_file(out.join("config.json")).unwrap();
    let mut expect = RunConfig::default();
    expect.packing.n = 150;
    expect.shear.gamma_max = 0.0;
    expect.contact.law = softshear::dem_core::ContactLaw::HertzMindlin;
    expect.contact.rolling = Some(softshear::dem_core::RollingResistance {
        kr_ratio: 0.25,
        mu_r: 0.05,
    });
    expect.compression.rolling = false;
    assert_eq!(c, expect);
    for bad in [["--rolling", "0.25"], ["--law", "hooke"]] {
        let e = failed(
            exe()
                .arg("run")
                .args(bad)
                .arg("-o")
                .arg(d.join("bad"))
                .output()
                .unwrap(),
        );
        assert!(e.contains(bad[0]), "{e}");
    }
}

#[test]
fn the_predictor_flags_reach_the_configuration() {
    let d = scratch_dir("predictor");
    let out = d.join("run");
    let run = |extra: &[&str], dir: &std::path::Path| {
        exe()
            .args(["run", "-n", "150", "--gamma-max", "0"])
            .args(extra)
            .arg("-o")
            .arg(dir)
            .output()
            .unwrap()
    };
    ok(run(
        &["--predictor", "0.5", "--predictor-max-displacement", "0.2"],
        &out,
    ));
    let c = RunConfig::from_file(out.join("config.json")).unwrap();
    assert_eq!(
        c.shear.predictor,
        Some(softshear::predictor::Predictor {
            scale: 0.5,
            max_displacement: Some(0.2)
        })
    );
    // `off` over a file that sets one, and the file's run without the flag.
    ok(run(
        &[
            "--config",
            out.join("config.json").to_str().unwrap(),
            "--predictor",
            "off",
        ],
        &d.join("off"),
    ));
    let off = RunConfig::from_file(d.join("off/config.json")).unwrap();
    assert_eq!(off.shear.predictor, None);
    let text = std::fs::read_to_string(d.join("off/config.json")).unwrap();
    assert!(!text.contains("predictor"), "{text}");
    let e = failed(run(
        &["--predictor-max-displacement", "0.2"],
        &d.join("lone"),
    ));
    assert!(e.contains("needs a predictor"), "{e}");
    let e = failed(run(&["--predictor", "on"], &d.join("word")));
    assert!(e.contains("neither `off` nor a scale"), "{e}");
    let e = failed(run(&["--predictor", "3"], &d.join("big")));
    assert!(e.contains("predictor.scale"), "{e}");
}

/// `--protocol simple-shear` reaches the configuration (and, by default,
/// names the output directory), `--protocol pure-shear` over a file that
/// says simple shear restores the default, which `config.json` then leaves
/// out; an unknown protocol lists the known ones. `softshear analyse`
/// takes the flag too.
#[test]
fn the_protocol_flag_reaches_the_configuration_and_the_output_directory() {
    let d = scratch_dir("protocol");
    let run = |extra: &[&str]| {
        exe()
            .current_dir(&d)
            .args(["run", "-n", "150", "--gamma-max", "0", "--seed", "2"])
            .args(extra)
            .output()
            .unwrap()
    };
    let said = ok(run(&["--protocol", "simple-shear"]));
    assert!(said.contains("softshear simple shear"), "{said}");
    let out = d.join("out/simple_shear_N150_s2");
    let c = RunConfig::from_file(out.join("config.json")).unwrap();
    let mut expect = RunConfig::default();
    expect.packing.n = 150;
    expect.packing.seed = 2;
    expect.shear.gamma_max = 0.0;
    expect.shear.protocol = softshear::ShearProtocol::SimpleShear;
    assert_eq!(c, expect);
    let text = std::fs::read_to_string(out.join("config.json")).unwrap();
    assert!(text.contains(r#""protocol": "simple-shear""#), "{text}");
    let file = out.join("config.json");
    ok(run(&[
        "--config",
        file.to_str().unwrap(),
        "--protocol",
        "pure-shear",
    ]));
    let pure = d.join("out/pure_shear_N150_s2");
    let c = RunConfig::from_file(pure.join("config.json")).unwrap();
    expect.shear.protocol = softshear::ShearProtocol::PureShear;
    assert_eq!(c, expect);
    let text = std::fs::read_to_string(pure.join("config.json")).unwrap();
    assert!(!text.contains("protocol"), "{text}");
    let e = failed(run(&["--protocol", "triaxial"]));
    assert!(
        e.contains("pure-shear") && e.contains("simple-shear") && e.contains("biaxial"),
        "{e}"
    );
    let help = ok(exe().args(["analyse", "--help"]).output().unwrap());
    assert!(
        help.contains("--protocol") && help.contains("simple-shear"),
        "{help}"
    );
}

#[test]
fn a_second_process_on_a_locked_run_directory_is_refused() {
    let d = scratch_dir("locked");
    let out = d.join("run");
    let lock = softshear::store::RunDir::new(&out).lock().unwrap();
    let e = failed(
        exe()
            .args(["run", "-n", "200", "--gamma-max", "0", "-o"])
            .arg(&out)
            .output()
            .unwrap(),
    );
    assert!(e.contains("in use by") && e.contains("run.lock"), "{e}");
    assert!(
        e.contains(&format!("pid {}", std::process::id())),
        "the holder's pid: {e}"
    );
    assert!(!out.join("config.json").exists());
    drop(lock);
}

#[test]
fn an_impossible_number_of_disks_is_a_clear_error_before_any_work() {
    let d = scratch_dir("huge");
    for n in ["10000000000", "3000000000"] {
        let out = exe()
            .args(["run", "-n", n, "-o"])
            .arg(d.join("run"))
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(1), "{out:?}");
        let e = String::from_utf8_lossy(&out.stderr);
        assert!(e.contains("`n`") && e.contains(n), "{e}");
        assert!(!d.join("run").join("config.json").exists());
    }
}

#[test]
fn a_full_standard_output_is_an_error_not_a_panic() {
    if !Path::new("/dev/full").exists() {
        test_support::outside_tool_missing("no /dev/full on this system");
        return;
    }
    let d = scratch_dir("devfull");
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .unwrap();
    let out = exe()
        .args(["run", "-n", "200", "--gamma-max", "0", "-o"])
        .arg(d.join("run"))
        .stdout(full)
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{e}");
    assert!(!e.contains("panicked"), "{e}");
    assert!(e.contains("cannot write to standard output"), "{e}");
    // The work itself was done.
    assert!(d.join("run").join("report.md").exists());
}

#[test]
fn sweep_command_end_to_end() {
    let d = scratch_dir("sweepcmd");
    let spec = d.join("spec.toml");
    std::fs::write(
        &spec,
        "seeds = [1, 2]\n[base]\npacking.n = 250\nshear.gamma_max = 0.001\n",
    )
    .unwrap();
    let dir = d.join("sweep");
    let s = ok(exe()
        .args(["sweep", "plan"])
        .arg(&spec)
        .arg("--out")
        .arg(&dir)
        .output()
        .unwrap());
    assert!(s.contains("2 tasks"), "{s}");
    let s = ok(exe().args(["sweep", "status"]).arg(&dir).output().unwrap());
    assert!(s.contains("2 tasks: 2 not-started"), "{s}");
    let e = failed(
        exe()
            .args(["sweep", "run"])
            .arg(&dir)
            .args(["--task", "2"])
            .output()
            .unwrap(),
    );
    assert!(e.contains("task 2 does not exist"), "{e}");
    ok(exe()
        .args(["sweep", "run"])
        .arg(&dir)
        .args(["--task", "1"])
        .output()
        .unwrap());
    let s = ok(exe().args(["sweep", "status"]).arg(&dir).output().unwrap());
    assert!(s.contains("1 done") && s.contains("1 not-started"), "{s}");
    let s = ok(exe().args(["sweep", "merge"]).arg(&dir).output().unwrap());
    assert!(
        s.contains("merged 1 of 2") && s.contains("missing tasks: 0"),
        "{s}"
    );
    let s = ok(exe()
        .args(["sweep", "local"])
        .arg(&dir)
        .args(["-j", "2"])
        .output()
        .unwrap());
    assert!(s.contains("1 ran, 1 skipped, 0 failed"), "{s}");
    let s = ok(exe()
        .args(["sweep", "slurm"])
        .arg(&dir)
        .args(["--max-parallel", "3", "--time", "00:10:00"])
        .output()
        .unwrap());
    assert!(s.contains("tasks 0-1"), "{s}");
    let script = std::fs::read_to_string(dir.join("sweep.sbatch")).unwrap();
    assert!(script.contains("#SBATCH --array=0-1%3"), "{script}");
    assert!(script.contains("#SBATCH --time=00:10:00"), "{script}");
    assert!(script.contains("logs/task_%a.log"), "{script}");
    let s = ok(exe()
        .args(["sweep", "slurm"])
        .arg(&dir)
        .arg("--unfinished")
        .output()
        .unwrap());
    assert!(s.contains("nothing to submit"), "{s}");
}
