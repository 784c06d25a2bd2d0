//! `drivelm report` renders in a real browser: a tiny run (one generated scene per split,
//! the prior backend fitted on train, six val frames) is reported, and Debian's headless
//! Chromium screenshots the page and dumps its DOM. The screenshot must be a PNG of the
//! window's size that is not one flat colour, and the DOM must hold the summary and exactly
//! one frame section per frame. Without Chromium the test fails: run `scripts/setup.sh`.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Frames the agent answers (and the report shows).
const FRAMES: usize = 6;
/// The browser window, px.
const WINDOW: (u32, u32) = (1280, 2000);
/// Longest any one step may take (Chromium's first start on a loaded machine is the
/// slowest, a few seconds).
const STEP_TIMEOUT: Duration = Duration::from_secs(120);

/// A fresh folder under the system's temporary folder, removed when dropped.
struct Scratch(PathBuf);

impl Scratch {
    fn new() -> Scratch {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos());
        let dir =
            std::env::temp_dir().join(format!("drivelm-report-{}-{nanos}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("create a temporary folder");
        Scratch(dir)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Runs `cmd` to completion within [`STEP_TIMEOUT`]; panics naming `what` on failure.
fn run(what: &str, cmd: &mut Command) -> Output {
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("{what}: cannot start: {e}"));
    // Drain both pipes on their own threads so that a full pipe never blocks the child.
    let drain = |pipe: Option<Box<dyn Read + Send>>| {
        std::thread::spawn(move || {
            let mut buf = Vec::new();
            if let Some(mut p) = pipe {
                let _ = p.read_to_end(&mut buf);
            }
            buf
        })
    };
    let out = drain(
        child
            .stdout
            .take()
            .map(|p| Box::new(p) as Box<dyn Read + Send>),
    );
    let err = drain(
        child
            .stderr
            .take()
            .map(|p| Box::new(p) as Box<dyn Read + Send>),
    );
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().expect("poll the child") {
            break s;
        }
        if start.elapsed() > STEP_TIMEOUT {
            let _ = child.kill();
            panic!("{what}: no result within {STEP_TIMEOUT:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let output = Output {
        status,
        stdout: out.join().unwrap_or_default(),
        stderr: err.join().unwrap_or_default(),
    };
    assert!(
        output.status.success(),
        "{what} failed ({}):\n{}\n{}",
        output.status,
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
    output
}

/// Chromium: `$CHROMIUM`, else `chromium` on the `PATH`.
fn chromium() -> PathBuf {
    if let Some(p) = std::env::var_os("CHROMIUM").map(PathBuf::from) {
        assert!(
            p.is_file(),
            "CHROMIUM={} is not a file: point it at a Chromium binary, or unset it and run \
             scripts/setup.sh, which installs Debian's `chromium` package",
            p.display()
        );
        return p;
    }
    std::env::var_os("PATH")
        .iter()
        .flat_map(std::env::split_paths)
        .map(|d| d.join("chromium"))
        .find(|p| p.is_file())
        .unwrap_or_else(|| {
            panic!(
                "headless Chromium not found (no `chromium` on the PATH, CHROMIUM not set): \
                 run scripts/setup.sh, which installs Debian's `chromium` package"
            )
        })
}

/// A headless Chromium command for `page` with its own fresh profile in `profile`.
fn headless(browser: &Path, profile: &Path, page: &Path) -> Command {
    let mut c = Command::new(browser);
    c.args([
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
    ])
    .arg(format!("--user-data-dir={}", profile.display()))
    .arg(format!("--window-size={},{}", WINDOW.0, WINDOW.1));
    c.arg(format!("file://{}", page.display()));
    c
}

/// Width, height and whether any two pixels differ, of a PNG file.
fn png_facts(path: &Path) -> (u32, u32, bool) {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .unwrap_or_else(|e| panic!("{}: not a PNG: {e}", path.display()));
    let mut buf = vec![0; reader.output_buffer_size().expect("a PNG of bounded size")];
    let info = reader
        .next_frame(&mut buf)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let px = info.color_type.samples() * usize::from(info.bit_depth as u8).div_ceil(8);
    let data = &buf[..info.buffer_size()];
    let first = &data[..px];
    let varied = data.chunks_exact(px).any(|p| p != first);
    (info.width, info.height, varied)
}

#[test]
fn report_renders_in_headless_chromium() {
    let browser = chromium();
    let drivelm = PathBuf::from(env!("CARGO_BIN_EXE_drivelm"));
    let tmp = Scratch::new();
    let (data, run_dir, page) = (
        tmp.0.join("data"),
        tmp.0.join("run"),
        tmp.0.join("report.html"),
    );
    let dl = |what: &str, args: &[&str]| {
        run(
            &format!("drivelm {what}"),
            Command::new(&drivelm)
                .current_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join(".."))
                .args(args),
        )
    };
    let d = data.to_str().expect("a UTF-8 temporary path");
    let prior = tmp.0.join("prior.json");
    let prior = prior.to_str().expect("a UTF-8 temporary path");
    let limit = FRAMES.to_string();
    let generate = |split: &str, seed: &str| {
        dl(
            "generate",
            &[
                "generate", "--split", split, "--scenes", "1", "--seed", seed, "--out", d,
                "--quiet",
            ],
        )
    };
    // The two splits in parallel: generating a scene is most of the test's time.
    std::thread::scope(|s| {
        let train = s.spawn(|| generate("train", "1"));
        generate("val", "2");
        train.join().expect("the train split's thread");
    });
    dl("fit-prior", &["fit-prior", "--data", d, "--out", prior]);
    dl(
        "agent",
        &[
            "agent",
            "--data",
            d,
            "--backend",
            "prior",
            "--prior",
            prior,
            "--out",
            run_dir.to_str().expect("a UTF-8 temporary path"),
            "--limit",
            &limit,
            "--quiet",
        ],
    );
    let page_s = page.to_str().expect("a UTF-8 temporary path");
    dl(
        "report",
        &["report", run_dir.to_str().expect("UTF-8"), "--out", page_s],
    );
    let html = std::fs::read_to_string(&page).expect("the report");
    for external in ["src=\"http", "href=\"http", "url(http", "<script", "<link"] {
        assert!(
            !html.contains(external),
            "the page is not self-contained: it holds {external}"
        );
    }

    // Screenshot and DOM in parallel, each browser with its own fresh profile.
    let shot = tmp.0.join("shot.png");
    let mut shooter = headless(&browser, &tmp.0.join("profile-shot"), &page);
    shooter.arg(format!("--screenshot={}", shot.display()));
    let shooting = std::thread::spawn(move || run("chromium --screenshot", &mut shooter));
    let mut dumper = headless(&browser, &tmp.0.join("profile-dom"), &page);
    dumper.arg("--dump-dom");
    let dom = String::from_utf8(run("chromium --dump-dom", &mut dumper).stdout)
        .expect("the DOM is UTF-8");
    shooting.join().expect("the screenshot thread");

    let (w, h, varied) = png_facts(&shot);
    assert_eq!((w, h), WINDOW, "screenshot size");
    assert!(varied, "the screenshot is a single colour");
    assert_eq!(
        dom.matches("<section class=\"summary\"").count(),
        1,
        "one summary section"
    );
    assert_eq!(
        dom.matches("<section class=\"frame\"").count(),
        FRAMES,
        "one section per frame:\n{}",
        &dom[..dom.len().min(2000)]
    );
    assert!(dom.contains(&format!("showing {FRAMES} of {FRAMES} frames")));
    // Every frame of generated data has its bird's-eye view and a motion record.
    assert_eq!(dom.matches("image missing").count(), 0);
    assert_eq!(dom.matches("class=\"tr-plan\"").count(), FRAMES);
}
