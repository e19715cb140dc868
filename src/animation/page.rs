//! The page around the data: HTML skeleton, inline style and player script.

use super::Animation;
use super::data;

const STYLE: &str = include_str!("page.css");
const SCRIPT: &str = include_str!("page.js");

/// Text made safe for HTML element content and attribute values.
fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            _ => out.push(c),
        }
    }
    out
}

/// The whole page.
pub(super) fn html(anim: &Animation) -> String {
    let title = escape(&anim.title);
    let names = anim
        .runs
        .iter()
        .map(|r| escape(&r.name))
        .collect::<Vec<_>>()
        .join(", ");
    format!(
        r#"<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{title}</title>
<style>
{STYLE}</style>
</head>
<body>
<h1>{title}</h1>
<div class="controls">
<button id="play" type="button">Play</button>
<input id="slider" type="range" min="0" max="0" step="1" value="0" aria-label="time">
<span id="time">t = 0 s</span>
<label>speed <select id="speed">
<option value="0.5">0.5x</option>
<option value="1" selected>1x</option>
<option value="2">2x</option>
<option value="4">4x</option>
</select></label>
</div>
<div id="columns"></div>
<noscript>This page animates the runs {names} with JavaScript, which is turned off.</noscript>
<script>
const DATA = {data};
</script>
<script>
{SCRIPT}</script>
</body>
</html>
"#,
        data = data::json(anim),
    )
}
