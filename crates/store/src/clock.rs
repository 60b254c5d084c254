//! Times as the store keeps them (Unix milliseconds) and as the API shows them (RFC 3339).

use time::OffsetDateTime;
use time::format_description::FormatItem;
use time::macros::format_description;

/// Milliseconds since the Unix epoch.
pub fn now_ms() -> i64 {
    unix_ms(OffsetDateTime::now_utc())
}

fn unix_ms(t: OffsetDateTime) -> i64 {
    // i128 nanoseconds to i64 milliseconds: i64 ms covers ±292 million years.
    (t.unix_timestamp_nanos() / 1_000_000) as i64
}

/// RFC 3339 UTC, to the millisecond, as the API has always written it.
const RFC3339_MS: &[FormatItem<'static>] =
    format_description!("[year]-[month]-[day]T[hour]:[minute]:[second].[subsecond digits:3]Z");

/// RFC 3339 UTC text of a Unix-millisecond time (`2026-12-15T12:00:00.250Z`).
pub fn rfc3339(ms: i64) -> String {
    OffsetDateTime::from_unix_timestamp_nanos(i128::from(ms) * 1_000_000)
        .ok()
        .and_then(|t| t.format(RFC3339_MS).ok())
        // Only a time outside the years ±9999 has no RFC 3339 form: say what it is.
        .unwrap_or_else(|| format!("unix ms {ms} (outside the years ±9999)"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rfc3339_of_known_instants() {
        assert_eq!(rfc3339(0), "1970-01-01T00:00:00.000Z");
        // 2000-02-29 (a leap day of a century leap year), 12:34:56.789.
        assert_eq!(rfc3339(951_827_696_789), "2000-02-29T12:34:56.789Z");
        assert_eq!(rfc3339(-1), "1969-12-31T23:59:59.999Z");
    }

    #[test]
    fn now_is_after_2026() {
        assert!(now_ms() > 1_767_225_600_000);
    }
}
