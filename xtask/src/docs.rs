//! `cargo xtask docs [--check]`: the book, the API reference, and a check
//! that the built site holds together and renders.

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, Result, bail};

use crate::{cargo, run, system};

/// `mdbook` on the PATH or in cargo's bin directory.
fn mdbook() -> Option<PathBuf> {
    let candidates = std::env::var_os("PATH")
        .map(|p| std::env::split_paths(&p).collect::<Vec<_>>())
        .unwrap_or_default()
        .into_iter()
        .chain(std::env::var_os("CARGO_HOME").map(|h| PathBuf::from(h).join("bin")))
        .chain(std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cargo/bin")));
    candidates.map(|d| d.join("mdbook")).find(|p| p.is_file())
}

/// The book (mdBook) and the API reference (rustdoc, copied to `api/`).
pub fn build(check: bool) -> Result<()> {
    let book = match mdbook() {
        Some(p) => p,
        None => {
            let mut install = cargo();
            install.args(["install", "mdbook", "--locked", "--version", "^0.4"]);
            run("install mdbook", install)?;
            mdbook().context("mdbook was installed but is not on the PATH or in ~/.cargo/bin")?
        }
    };
    let mut api = cargo();
    api.args([
        "doc",
        "--no-deps",
        "--lib",
        "--workspace",
        "--exclude",
        "xtask",
    ]);
    run("API reference", api)?;
    let mut build = Command::new(book);
    build.args(["build", "docs"]);
    run("book", build)?;
    let target =
        std::env::var_os("CARGO_TARGET_DIR").map_or_else(|| PathBuf::from("target"), PathBuf::from);
    copy_dir(&target.join("doc"), Path::new("docs/book/api"))?;
    eprintln!(
        "xtask: docs: docs/book/index.html (API reference in docs/book/api/recede/index.html)"
    );
    if check {
        let images = check_links(Path::new("docs/book"))?;
        let sources: Vec<String> = images
            .iter()
            .map(|p| format!("file://{}", p.display()))
            .collect();
        check_images_decode(&sources, "the book's")?;
        screenshot(
            Path::new("docs/book/benchmarks.html"),
            Path::new("docs/book/benchmarks.png"),
        )?;
    }
    Ok(())
}

fn copy_dir(from: &Path, to: &Path) -> Result<()> {
    std::fs::create_dir_all(to).with_context(|| format!("creating {}", to.display()))?;
    for entry in std::fs::read_dir(from).with_context(|| format!("reading {}", from.display()))? {
        let entry = entry?;
        let dest = to.join(entry.file_name());
        if entry.file_type()?.is_dir() {
            copy_dir(&entry.path(), &dest)?;
        } else {
            std::fs::copy(entry.path(), &dest)
                .with_context(|| format!("copying to {}", dest.display()))?;
        }
    }
    Ok(())
}

/// Local `href`/`src` targets of the book's pages (not the API reference,
/// which rustdoc checks itself) that do not exist; fails listing them.
/// Returns the images the pages show (resolved, each once).
fn check_links(book: &Path) -> Result<Vec<PathBuf>> {
    let mut pages = Vec::new();
    collect_html(book, &book.join("api"), &mut pages)?;
    let (mut checked, mut broken) = (0, Vec::new());
    let mut images = std::collections::BTreeSet::new();
    for page in &pages {
        let html =
            std::fs::read_to_string(page).with_context(|| format!("reading {}", page.display()))?;
        for target in local_targets(&html) {
            checked += 1;
            let resolved = page.parent().unwrap_or(book).join(&target);
            if !resolved.exists() {
                broken.push(format!("{}: {target}", page.display()));
            } else if is_image(&target) {
                images.insert(std::fs::canonicalize(&resolved)?);
            }
        }
    }
    if !broken.is_empty() {
        bail!(
            "{} broken local links or images:\n  {}",
            broken.len(),
            broken.join("\n  ")
        );
    }
    eprintln!(
        "xtask: docs --check: {} pages, {checked} local links and images, none broken",
        pages.len()
    );
    Ok(images.into_iter().collect())
}

fn is_image(target: &str) -> bool {
    let t = target.to_ascii_lowercase();
    [".svg", ".png", ".jpg", ".jpeg", ".gif", ".webp"]
        .iter()
        .any(|e| t.ends_with(e))
}

/// The flags headless Chromium needs here: no sandbox as root, no
/// background networking on a closed network, a fresh profile.
fn chromium_command(profile: &Path) -> Result<Command> {
    let chromium = system::ensure_chromium()?;
    let mut cmd = Command::new(chromium);
    cmd.args([
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
    ]);
    cmd.arg(format!("--user-data-dir={}", profile.display()));
    // Chromium logs D-Bus errors on a machine without a session bus.
    cmd.stderr(std::process::Stdio::null());
    Ok(cmd)
}

/// A standalone page (the main job's report): every image it shows
/// decodes in Chromium, and it renders to a screenshot beside it.
pub fn check_page(page: &Path) -> Result<()> {
    let html =
        std::fs::read_to_string(page).with_context(|| format!("reading {}", page.display()))?;
    let dir = std::fs::canonicalize(page.parent().unwrap_or(Path::new(".")))?;
    let sources: Vec<String> = image_sources(&html)
        .into_iter()
        .map(|s| {
            if s.starts_with("data:") || s.contains("://") {
                s
            } else {
                format!("file://{}", dir.join(s).display())
            }
        })
        .collect();
    if sources.is_empty() {
        bail!("{} shows no image", page.display());
    }
    check_images_decode(&sources, "the report's")?;
    screenshot(page, &page.with_extension("png"))
}

/// The `src` of every `<img>` in `html`.
fn image_sources(html: &str) -> Vec<String> {
    html.split("<img")
        .skip(1)
        .filter_map(|tag| {
            let tag = &tag[..tag.find('>')?];
            let start = tag.find("src=\"")? + 5;
            let end = tag[start..].find('"')?;
            Some(tag[start..start + end].to_string())
        })
        .collect()
}

/// Every image in `sources` (URLs), decoded by Chromium: a page of `<img>`
/// elements whose `decode()` promises write each result into the DOM,
/// dumped after the scripts ran. A file that exists but is not a valid
/// image (a truncated SVG, a PNG that is text) fails here.
fn check_images_decode(sources: &[String], whose: &str) -> Result<()> {
    let mut html = String::from(
        "<!doctype html><meta charset=utf-8><body><pre id=out></pre><script>\nconst srcs = [",
    );
    for s in sources {
        html.push_str(&format!("\"{s}\","));
    }
    html.push_str(
        "];\nPromise.all(srcs.map((s, k) => { const i = new Image(); i.src = s;\n  \
         return i.decode().then(() => `ok ${i.naturalWidth} ${i.naturalHeight} ${k}`,\n    \
         () => `broken 0 0 ${k}`); }))\n\
         .then(r => { document.getElementById('out').textContent = 'done\\n' + r.join('\\n') + '\\n'; });\n\
         </script>",
    );
    let dir = std::env::temp_dir().join(format!("recede-image-check-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let page = dir.join("images.html");
    std::fs::write(&page, html)?;
    let mut cmd = chromium_command(&dir.join("profile"))?;
    cmd.args([
        "--allow-file-access-from-files",
        "--virtual-time-budget=20000",
        "--dump-dom",
    ]);
    cmd.arg(format!("file://{}", page.display()));
    let out = cmd.output().context("could not start Chromium")?;
    let _ = std::fs::remove_dir_all(&dir);
    let dom = String::from_utf8_lossy(&out.stdout);
    if !dom.contains("done") {
        bail!(
            "Chromium did not finish decoding {whose} images (status {})",
            out.status
        );
    }
    // One line per image: `ok|broken <width> <height> <index>`.
    let mut decoded = vec![false; sources.len()];
    for line in dom.lines() {
        let f: Vec<&str> = line.split_whitespace().collect();
        if let [status, w, h, k] = f[..] {
            let k: usize = k.parse().unwrap_or(usize::MAX);
            let sized =
                w.parse::<u32>().is_ok_and(|w| w > 0) && h.parse::<u32>().is_ok_and(|h| h > 0);
            if let Some(d) = decoded.get_mut(k) {
                *d = status == "ok" && sized;
            }
        }
    }
    let failed: Vec<String> = decoded
        .iter()
        .zip(sources)
        .filter(|(d, _)| !**d)
        .map(|(_, s)| s.chars().take(100).collect())
        .collect();
    if !failed.is_empty() {
        bail!(
            "{} of {} of {whose} images did not decode in Chromium (or are empty):\n  {}",
            failed.len(),
            sources.len(),
            failed.join("\n  ")
        );
    }
    let ok = sources.len();
    eprintln!("xtask: {ok} of {whose} images decoded by Chromium, none broken or empty");
    Ok(())
}

fn collect_html(dir: &Path, skip: &Path, out: &mut Vec<PathBuf>) -> Result<()> {
    for entry in std::fs::read_dir(dir).with_context(|| format!("reading {}", dir.display()))? {
        let path = entry?.path();
        if path == skip {
            continue;
        }
        if path.is_dir() {
            collect_html(&path, skip, out)?;
        } else if path.extension().is_some_and(|e| e == "html") {
            out.push(path);
        }
    }
    Ok(())
}

/// The local targets of `href="…"` and `src="…"` in `html`, without
/// fragment or query; external, `mailto:`, `javascript:` and pure-fragment
/// links are left out.
fn local_targets(html: &str) -> Vec<String> {
    let mut out = Vec::new();
    for attr in ["href=\"", "src=\""] {
        let mut rest = html;
        while let Some(i) = rest.find(attr) {
            rest = &rest[i + attr.len()..];
            let Some(end) = rest.find('"') else { break };
            let value = &rest[..end];
            let external = value.contains("://")
                || value.starts_with("mailto:")
                || value.starts_with("javascript:")
                || value.starts_with("data:")
                || value.starts_with('#')
                || value.is_empty();
            if !external {
                let path = value.split(['#', '?']).next().unwrap_or("");
                if !path.is_empty() {
                    out.push(path.to_string());
                }
            }
        }
    }
    out
}

/// Renders `page` in headless Chromium to `png`.
fn screenshot(page: &Path, png: &Path) -> Result<()> {
    let page =
        std::fs::canonicalize(page).with_context(|| format!("{} missing", page.display()))?;
    let png_abs = std::env::current_dir()?.join(png);
    let profile = std::env::temp_dir().join(format!("recede-chromium-{}", std::process::id()));
    let mut cmd = chromium_command(&profile)?;
    cmd.args([
        "--hide-scrollbars",
        "--window-size=1280,2400",
        "--virtual-time-budget=5000",
    ]);
    cmd.arg(format!("--screenshot={}", png_abs.display()));
    cmd.arg(format!("file://{}", page.display()));
    run("render the page", cmd)?;
    let _ = std::fs::remove_dir_all(&profile);
    let size = std::fs::metadata(&png_abs).map(|m| m.len()).unwrap_or(0);
    if size == 0 {
        bail!("Chromium wrote no screenshot to {}", png_abs.display());
    }
    eprintln!(
        "xtask: screenshot of {}: {} ({size} bytes)",
        page.display(),
        png.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::local_targets;

    #[test]
    fn local_targets_skip_external_and_fragments() {
        let html = r##"<a href="guide/sqp.html#limits">x</a><img src="results/growth.svg">
            <a href="https://x.org/a">e</a><a href="#top">t</a><a href="mailto:a@b">m</a>"##;
        assert_eq!(
            local_targets(html),
            vec!["guide/sqp.html", "results/growth.svg"]
        );
    }
}
