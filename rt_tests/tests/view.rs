//! `vgt report`, `vgt monitor` and `vgt replay` as an operator uses them: the report of a
//! recorded docking run opened in a real browser (headless Chromium) and seen to show its
//! figures; the monitor in a pseudo-terminal (tmux) following a replay and a live trio and
//! quitting on `q`; broken logs refused with exit status 2, row and column named.

use rt_tests::ipc::{unique_domain, unique_prefix};
use rt_tests::process::ChildGuard;
use rt_tests::terminal::{temp_dir, Tmux};
use rt_tests::trio::launch_vgt;
use rt_tests::workspace::binary;
use std::collections::HashSet;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

/// `vgt simulate --record` of the docking scenario into `path`.
fn record_docking(path: &Path) {
    let out = Command::new(binary("vgt"))
        .args(["simulate", "--scenario", "docking", "--record"])
        .arg(path)
        .env("RUST_LOG", "warn")
        .output()
        .expect("vgt simulate runs");
    assert!(
        out.status.success(),
        "vgt simulate failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// What a screenshot shows.
struct Shot {
    width: u32,
    height: u32,
    /// Distinct colours.
    colours: usize,
    /// Fraction of pixels that are not white.
    ink: f64,
    /// Pixels in warm colours, orange to red: the figures' actuators (orange) and limits
    /// (red). The page's own text is grey, its links blue, its tables pale blue.
    warm: usize,
    /// Distinct warm colours (anti-aliased lines give many).
    warm_colours: usize,
}

/// Headless Chromium's screenshot of `url`, decoded.
fn screenshot(url: &str, dir: &Path, name: &str) -> Shot {
    let profile = dir.join(format!("chromium-profile-{name}"));
    let png_path = dir.join(format!("{name}.png"));
    let out = Command::new("chromium")
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--hide-scrollbars",
            "--window-size=1100,3200",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg(format!("--screenshot={}", png_path.display()))
        .arg(url)
        .output()
        .expect("chromium runs (scripts/test.sh installs it: apt-get install chromium)");
    assert!(
        png_path.is_file(),
        "chromium wrote no screenshot ({}): {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    let decoder = png::Decoder::new(std::io::BufReader::new(
        std::fs::File::open(&png_path).unwrap(),
    ));
    let mut reader = decoder.read_info().expect("a PNG");
    let mut buf = vec![0; reader.output_buffer_size().expect("size")];
    let info = reader.next_frame(&mut buf).expect("one frame");
    let channels = info.color_type.samples();
    let pixels = &buf[..info.buffer_size()];
    let mut colours = HashSet::new();
    let mut warm_colours = HashSet::new();
    let (mut inked, mut warm) = (0usize, 0usize);
    for px in pixels.chunks_exact(channels) {
        let rgb = [px[0], px[1 % channels], px[2 % channels]];
        colours.insert(rgb);
        if rgb != [255, 255, 255] {
            inked += 1;
        }
        let [r, g, b] = rgb.map(i32::from);
        if r > 150 && r - b > 80 && r >= g {
            warm += 1;
            warm_colours.insert(rgb);
        }
    }
    let n = pixels.len() / channels;
    Shot {
        width: info.width,
        height: info.height,
        colours: colours.len(),
        ink: inked as f64 / n as f64,
        warm,
        warm_colours: warm_colours.len(),
    }
}

#[test]
fn the_report_of_a_recorded_docking_run_shows_its_figures_in_a_browser() {
    let dir = temp_dir("report-browser");
    let log = dir.path().join("docking.csv");
    record_docking(&log);
    let out_dir = dir.path().join("docking-report");
    let out = Command::new(binary("vgt"))
        .arg("report")
        .arg(&log)
        .arg("--out")
        .arg(&out_dir)
        .output()
        .expect("vgt report runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "vgt report failed: {stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("index.html"), "{stdout}");
    let index = out_dir.join("index.html");
    let html = std::fs::read_to_string(&index).expect("index.html written");
    let mut figures = 0;
    for part in html.split("src=\"").skip(1) {
        let file = part.split('"').next().unwrap();
        let path = out_dir.join(file);
        let text = std::fs::read_to_string(&path)
            .unwrap_or_else(|e| panic!("{file} is referenced but cannot be read: {e}"));
        roxmltree::Document::parse(&text).unwrap_or_else(|e| panic!("{file}: {e}"));
        figures += 1;
    }
    assert!(figures >= 11, "{figures} figures on the page");

    let blank = screenshot("about:blank", dir.path(), "blank");
    let url = format!("file://{}", index.display());
    let page = screenshot(&url, dir.path(), "report");
    assert_eq!((page.width, page.height), (blank.width, blank.height));
    assert!(
        blank.colours <= 2 && blank.ink < 0.01 && blank.warm == 0,
        "a blank page is blank: {} colours",
        blank.colours
    );
    // The page's top 3200 px hold the summary and the first two shape figures: actuators
    // in orange, battens in blue, the planes filled, anti-aliased.
    assert!(page.colours > 50, "only {} distinct colours", page.colours);
    assert!(
        page.ink > 0.03,
        "only {:.1} % of the page is not white",
        page.ink * 100.0
    );
    assert!(
        page.warm > 5_000 && page.warm_colours > 20,
        "the figures did not render: {} orange-red pixels in {} colours",
        page.warm,
        page.warm_colours
    );
    // The same page without its figures would not pass: the images are what is counted.
    let bare = out_dir.join("bare.html");
    std::fs::write(&bare, html.replace("<img src=\"", "<img data-src=\"")).unwrap();
    let without = screenshot(&format!("file://{}", bare.display()), dir.path(), "bare");
    eprintln!(
        "report page: {} colours, {:.1} % ink, {} orange-red pixels in {} colours; without \
         figures: {} orange-red pixels",
        page.colours,
        page.ink * 100.0,
        page.warm,
        page.warm_colours,
        without.warm
    );
    assert!(
        without.warm < page.warm / 10,
        "the check cannot tell figures from text: {} vs {} orange-red pixels",
        without.warm,
        page.warm
    );
}

#[test]
fn broken_logs_are_refused_with_status_2_naming_row_and_column() {
    let dir = temp_dir("broken-logs");
    let good = dir.path().join("good.csv");
    record_docking(&good);
    // The broken copies below count rows from the header: they leave out the metadata lines.
    let text = without_metadata(&std::fs::read_to_string(&good).unwrap());
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();

    // A missing required column.
    let col = header.iter().position(|c| *c == "pos_err_m").unwrap();
    let dropped: String = text
        .lines()
        .map(|l| {
            l.split(',')
                .enumerate()
                .filter(|(i, _)| *i != col)
                .map(|(_, c)| c)
                .collect::<Vec<_>>()
                .join(",")
                + "\n"
        })
        .collect();
    let missing = dir.path().join("missing.csv");
    std::fs::write(&missing, dropped).unwrap();

    // A non-numeric cell in row 12 and a short row 20.
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let len_col = header.iter().position(|c| *c == "len_3_1_m").unwrap();
    let mut cells: Vec<String> = lines[12].split(',').map(str::to_string).collect();
    cells[len_col] = "oops".into();
    lines[12] = cells.join(",");
    let broken = dir.path().join("broken.csv");
    std::fs::write(&broken, lines.join("\n")).unwrap();
    let mut short_lines: Vec<String> = text.lines().map(str::to_string).collect();
    short_lines[20] = short_lines[20]
        .split(',')
        .take(40)
        .collect::<Vec<_>>()
        .join(",");
    let short = dir.path().join("short.csv");
    std::fs::write(&short, short_lines.join("\n")).unwrap();

    let cases = [
        (&missing, vec!["pos_err_m"]),
        (&broken, vec!["row 12", "len_3_1_m", "oops"]),
        (&short, vec!["row 20", header[40]]),
    ];
    for (log, words) in cases {
        let out_dir = dir.path().join("never-written");
        for sub in ["report", "replay"] {
            let mut cmd = Command::new(binary("vgt"));
            cmd.arg(sub).arg(log);
            if sub == "report" {
                cmd.arg("--out").arg(&out_dir);
            } else {
                cmd.args(["--prefix", unique_prefix("broken").as_str()])
                    .args(["--domain", &unique_domain()]);
            }
            let out = cmd.output().expect("vgt runs");
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert_eq!(
                out.status.code(),
                Some(2),
                "vgt {sub} {}: {stderr}",
                log.display()
            );
            for w in &words {
                assert!(stderr.contains(w), "vgt {sub}: {w:?} not in {stderr:?}");
            }
        }
        assert!(!out_dir.exists(), "a broken log left a report behind");
    }
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("partial") || n.contains("never"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

/// The monitor's command line for tmux: the monitor, then its exit status; the shell then
/// stays (a pane whose process exits at once may lose its last output), until the tmux
/// server is killed.
fn monitor_command(prefix: &str, domain: &str) -> String {
    format!(
        "{} monitor --prefix {prefix} --domain {domain}; echo \"monitor exited $?\"; exec sleep 600",
        binary("vgt").display()
    )
}

/// The step number the monitor shows in its `step N` field, if any.
fn shown_step(screen: &str) -> Option<u64> {
    let i = screen.find("mode running   step ")?;
    screen[i + "mode running   step ".len()..]
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// Quits with `key` (`q` or `C-c`), checks the exit status and that the dashboard is gone
/// from the screen.
fn quit(tmux: &Tmux, key: &str) {
    tmux.keys(key).unwrap();
    let screen = tmux
        .wait_for(Duration::from_secs(10), |s| {
            s.contains("monitor exited").then(|| s.to_string())
        })
        .unwrap();
    assert!(screen.contains("monitor exited 0"), "{screen}");
    // The alternate screen was left: the shell's screen is back, with no dashboard on it.
    assert!(
        !screen.contains("VGT monitor"),
        "the dashboard was left on the terminal: {screen}"
    );
}

#[test]
fn the_monitor_follows_a_replay_from_before_its_start_to_after_its_end() {
    let dir = temp_dir("monitor-replay");
    let log = dir.path().join("docking.csv");
    record_docking(&log);
    let prefix = unique_prefix("monitor-replay").to_string();
    let domain = unique_domain();
    let tmux = Tmux::start("replay", &monitor_command(&prefix, &domain), 150, 50).unwrap();
    // Started before the run: it waits for it.
    tmux.wait_for(Duration::from_secs(20), |s| {
        (s.contains("VGT monitor") && s.contains("waiting")).then_some(())
    })
    .unwrap();
    let replay = ChildGuard::spawn(
        "vgt replay",
        Command::new(binary("vgt"))
            .arg("replay")
            .arg(&log)
            .args(["--speed", "8", "--prefix", &prefix, "--domain", &domain])
            .env("IOX2_LOG_LEVEL", "Error"),
    )
    .unwrap();
    replay
        .expect_line(Duration::from_secs(20), |l| l.starts_with("replaying"))
        .unwrap();
    let first = tmux
        .wait_for(Duration::from_secs(30), |s| {
            (s.contains("live: replay")).then_some(())?;
            shown_step(s)
        })
        .unwrap();
    // The step moves on while the run goes.
    let later = tmux
        .wait_for(Duration::from_secs(30), |s| {
            shown_step(s).filter(|&k| k >= first + 10)
        })
        .unwrap();
    assert!(later > first);
    tmux.wait_for(Duration::from_secs(30), |s| {
        s.contains("stage docking").then_some(())
    })
    .unwrap();
    // The replay ends (a 174 s run at 8x: about 22 s): the monitor says so.
    replay
        .expect_line(Duration::from_secs(90), |l| {
            l.starts_with("replay finished")
        })
        .unwrap();
    let screen = tmux
        .wait_for(Duration::from_secs(20), |s| {
            s.contains("run ended").then(|| s.to_string())
        })
        .unwrap();
    assert!(
        screen.contains("mode running"),
        "last values kept: {screen}"
    );
    quit(&tmux, "C-c");
}

#[test]
fn the_monitor_follows_a_live_trio() {
    let (launch, prefix, domain) = launch_vgt("monitor-live", &["--timeout-s", "60"]);
    let tmux = Tmux::start("live", &monitor_command(&prefix, &domain), 150, 50).unwrap();
    launch
        .expect_line(Duration::from_secs(30), |l| l.starts_with("launched"))
        .unwrap();
    let first = tmux
        .wait_for(Duration::from_secs(40), |s| {
            (s.contains("live:") && s.contains("supervisor")).then_some(())?;
            shown_step(s)
        })
        .unwrap();
    let later = tmux
        .wait_for(Duration::from_secs(30), |s| {
            shown_step(s).filter(|&k| k >= first + 5)
        })
        .unwrap();
    assert!(later > first);
    let screen = tmux.screen().unwrap();
    for want in [
        "simulator",
        "actuator_proxy",
        "b4a2",
        "frames sent",
        "σ_min task",
    ] {
        assert!(screen.contains(want), "{want:?} not on screen:\n{screen}");
    }
    // The bus is real here: frames were exchanged.
    assert!(!screen.contains("frames sent 0,"), "{screen}");
    quit(&tmux, "q");
    drop(launch);
}

#[test]
fn after_a_run_ended_the_monitor_and_status_say_how_it_ended() {
    let (mut launch, prefix, domain) = launch_vgt("monitor-after", &["--timeout-s", "6"]);
    let ended = launch
        .wait_timeout(Duration::from_secs(180))
        .expect("the launcher stops at its time limit");
    assert_eq!(ended.code(), Some(1), "{}", launch.stderr());
    let ending = "did not finish within 6 s";

    // Wide enough that the ending is on one line of the dashboard's top box.
    let tmux = Tmux::start("after", &monitor_command(&prefix, &domain), 300, 50).unwrap();
    let screen = tmux
        .wait_for(Duration::from_secs(30), |s| {
            s.contains("its last run ended").then(|| s.to_string())
        })
        .unwrap();
    assert!(screen.contains(ending), "{screen}");
    quit(&tmux, "q");

    let status = |json: bool| {
        let mut cmd = Command::new(binary("vgt"));
        cmd.args(["status", "--prefix", &prefix, "--domain", &domain]);
        if json {
            cmd.arg("--json");
        }
        let out = cmd.output().unwrap();
        assert_eq!(out.status.code(), Some(1), "no live process: exit 1");
        String::from_utf8(out.stdout).unwrap()
    };
    let text = status(false);
    assert!(
        text.contains("last run ended") && text.contains(ending),
        "{text}"
    );
    let json: serde_json::Value = serde_json::from_str(status(true).trim()).unwrap();
    let last = json["last_run"].as_str().unwrap_or_default();
    assert!(
        last.starts_with("ended ") && last.contains(ending),
        "{json}"
    );

    // A prefix never launched is told apart: no last run.
    let never = unique_prefix("never-launched").to_string();
    let out = Command::new(binary("vgt"))
        .args(["status", "--json", "--prefix", &never, "--domain", &domain])
        .output()
        .unwrap();
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(json["last_run"].is_null(), "{json}");
}

#[test]
fn the_python_subscriber_reads_a_replay_as_a_live_run() {
    use rt_tests::python;
    python::check_bindings().expect("iceoryx2's Python bindings (scripts/test.sh installs them)");
    let dir = temp_dir("replay-python");
    let log_path = dir.path().join("docking.csv");
    record_docking(&log_path);
    let text = without_metadata(&std::fs::read_to_string(&log_path).unwrap());
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let first_len = header.iter().position(|c| *c == "len_1_0_m").unwrap();
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| {
            l.split(',')
                .skip(first_len)
                .take(12)
                .map(|c| c.parse().unwrap())
                .collect()
        })
        .collect();
    let prefix = unique_prefix("replay-python").to_string();
    let domain = unique_domain();
    // --speed 4: the services' period is the rig's 0.25 s / 4.
    let period_ns = (250_000_000u64 / 4).to_string();
    let sub = ChildGuard::spawn(
        "subscribe.py",
        python::command("subscribe.py").args([
            "--prefix",
            &prefix,
            "--domain",
            &domain,
            "--period-ns",
            &period_ns,
            "--count",
            "20",
            "--timeout-s",
            "60",
        ]),
    )
    .unwrap();
    sub.expect_line(Duration::from_secs(30), |l| l.contains("\"ready\""))
        .unwrap();
    let _replay = ChildGuard::spawn(
        "vgt replay",
        Command::new(binary("vgt"))
            .arg("replay")
            .arg(&log_path)
            .args(["--speed", "4", "--prefix", &prefix, "--domain", &domain])
            .env("IOX2_LOG_LEVEL", "Error"),
    )
    .unwrap();
    let (mut states, mut verdicts) = (0, 0);
    loop {
        let line = sub
            .next_line(Duration::from_secs(60))
            .unwrap_or_else(|| panic!("subscribe.py stopped: {}", sub.stderr()));
        let v: serde_json::Value = serde_json::from_str(&line).unwrap();
        match v["type"].as_str().unwrap() {
            "sample" => {
                let p = &v["payload"];
                match v["service"].as_str().unwrap() {
                    "actuator_state" => {
                        // The recorded lengths, bit for bit, at the recorded step.
                        let step = p["header"]["step"].as_u64().unwrap() as usize;
                        let got: Vec<f64> = p["lengths_m"].as_array().unwrap()[..12]
                            .iter()
                            .map(|x| x.as_f64().unwrap())
                            .collect();
                        assert_eq!(got, rows[step], "step {step}");
                        states += 1;
                    }
                    "verdict" => {
                        assert_eq!(p["kind"].as_u64(), Some(1), "approved: {line}");
                        verdicts += 1;
                    }
                    other => panic!("unexpected service {other}"),
                }
            }
            "invalid" => panic!("a replayed sample broke the contract: {line}"),
            "done" => break,
            "timeout" => panic!("subscribe.py timed out: {line}"),
            _ => {}
        }
    }
    assert!(
        states >= 20 && verdicts >= 20,
        "{states} states, {verdicts} verdicts"
    );
}

/// A run log's text without its `#` metadata lines: the header first.
fn without_metadata(text: &str) -> String {
    text.lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| format!("{l}\n"))
        .collect()
}
