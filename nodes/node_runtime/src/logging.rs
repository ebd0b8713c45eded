//! Console output as rcutils writes it: `RCUTILS_CONSOLE_OUTPUT_FORMAT` (default
//! `[{severity}] [{time}] [{name}]: {message}`) with its tokens `{severity}`, `{name}`,
//! `{message}`, `{function_name}`, `{file_name}`, `{line_number}`, `{time}` (seconds with
//! nanoseconds), `{time_as_nanoseconds}` and `{date_time_with_ms}`; times are the system
//! clock, as rcutils stamps every record (also the ones sent to `/rosout`).

/// rcutils' default console format.
pub const DEFAULT_FORMAT: &str = "[{severity}] [{time}] [{name}]: {message}";

/// One log record's fields.
pub struct Record<'a> {
    pub severity: &'a str,
    pub name: &'a str,
    pub message: &'a str,
    pub function_name: &'a str,
    pub file_name: &'a str,
    pub line_number: u32,
    /// System time, ns since the Unix epoch.
    pub time_ns: i64,
}

/// The console format from the environment (rcutils reads it once at start).
pub fn format_from_env() -> String {
    match std::env::var("RCUTILS_CONSOLE_OUTPUT_FORMAT") {
        Ok(f) if !f.is_empty() => f,
        _ => DEFAULT_FORMAT.to_string(),
    }
}

/// rcutils' severity names.
pub fn severity(level: log::Level) -> &'static str {
    match level {
        log::Level::Error => "ERROR",
        log::Level::Warn => "WARN",
        log::Level::Info => "INFO",
        log::Level::Debug | log::Level::Trace => "DEBUG",
    }
}

/// `{date_time_with_ms}`: UTC `YYYY-MM-DD HH:MM:SS.mmm` (civil date from days since 1970).
fn date_time_with_ms(ns: i64) -> String {
    let secs = ns.div_euclid(1_000_000_000);
    let ms = ns.rem_euclid(1_000_000_000) / 1_000_000;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Howard Hinnant's days-to-civil algorithm.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}-{m:02}-{d:02} {:02}:{:02}:{:02}.{ms:03}", rem / 3600, rem % 3600 / 60, rem % 60)
}

/// The console line of `r` in `format` (unknown tokens are left as written, as rcutils does).
pub fn render(format: &str, r: &Record) -> String {
    let mut out = String::with_capacity(format.len() + r.message.len() + 32);
    let mut rest = format;
    while let Some(i) = rest.find('{') {
        out.push_str(&rest[..i]);
        let Some(j) = rest[i..].find('}').map(|j| j + i) else {
            out.push_str(&rest[i..]);
            return out;
        };
        match &rest[i + 1..j] {
            "severity" => out.push_str(r.severity),
            "name" => out.push_str(r.name),
            "message" => out.push_str(r.message),
            "function_name" => out.push_str(r.function_name),
            "file_name" => out.push_str(r.file_name),
            "line_number" => out.push_str(&r.line_number.to_string()),
            "time" => out.push_str(&format!("{}.{:09}", r.time_ns.div_euclid(1_000_000_000), r.time_ns.rem_euclid(1_000_000_000))),
            "time_as_nanoseconds" => out.push_str(&r.time_ns.to_string()),
            "date_time_with_ms" => out.push_str(&date_time_with_ms(r.time_ns)),
            _ => out.push_str(&rest[i..=j]),
        }
        rest = &rest[j + 1..];
    }
    out.push_str(rest);
    out
}

/// The system time, ns since the Unix epoch.
pub fn system_time_ns() -> i64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos() as i64).unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(time_ns: i64) -> Record<'static> {
        Record { severity: "WARN", name: "uav1.sim_plant", message: "low battery", function_name: "pipeline::plant", file_name: "main.rs", line_number: 42, time_ns }
    }

    #[test]
    fn the_default_format_is_rcutils_with_seconds_and_nanoseconds() {
        assert_eq!(render(DEFAULT_FORMAT, &rec(1_765_000_000_012_345_678)), "[WARN] [1765000000.012345678] [uav1.sim_plant]: low battery");
    }

    #[test]
    fn every_rcutils_token_renders_and_unknown_ones_stay() {
        let f = "{time_as_nanoseconds} {severity} {name} {function_name} {file_name}:{line_number} {date_time_with_ms} {nope} {message}";
        // 2026-12-15 06:42:58.123 UTC (independently: `date -u -d @1797316978`).
        assert_eq!(render(f, &rec(1_797_316_978_123_000_000)), "1797316978123000000 WARN uav1.sim_plant pipeline::plant main.rs:42 2026-12-15 06:42:58.123 {nope} low battery");
        assert_eq!(render("{message", &rec(0)), "{message");
        assert_eq!(date_time_with_ms(0), "1970-01-01 00:00:00.000");
        assert_eq!(date_time_with_ms(951_782_400_000_000_000), "2000-02-29 00:00:00.000");
    }
}
