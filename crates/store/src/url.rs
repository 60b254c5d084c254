//! Where a store is: `sqlite://PATH` (or a bare file path) or `postgres://…`.

use std::path::PathBuf;

use crate::StoreError;

/// The engine behind a store.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Backend {
    /// One SQLite file: the embedded default.
    Sqlite,
    /// A PostgreSQL server shared by many processes.
    Postgres,
}

impl Backend {
    /// `sqlite` or `postgres`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Sqlite => "sqlite",
            Self::Postgres => "postgres",
        }
    }
}

/// A store's address.
#[derive(Clone, PartialEq, Eq)]
pub enum DatabaseUrl {
    /// A SQLite file (created if missing).
    Sqlite(PathBuf),
    /// A PostgreSQL connection URL.
    Postgres(String),
}

impl DatabaseUrl {
    /// The engine.
    pub fn backend(&self) -> Backend {
        match self {
            Self::Sqlite(_) => Backend::Sqlite,
            Self::Postgres(_) => Backend::Postgres,
        }
    }

    /// The URL sqlx opens: a SQLite path is percent-encoded where sqlx would read `%`, `?`
    /// or `#` as URL syntax, and opened read-write-create.
    pub(crate) fn sqlx_url(&self) -> String {
        match self {
            Self::Sqlite(path) => {
                let text = path.to_string_lossy();
                let escaped = text
                    .replace('%', "%25")
                    .replace('?', "%3F")
                    .replace('#', "%23");
                format!("sqlite://{escaped}?mode=rwc")
            }
            Self::Postgres(url) => url.clone(),
        }
    }
}

impl std::str::FromStr for DatabaseUrl {
    type Err = StoreError;

    /// `postgres://…` or `postgresql://…`; `sqlite://PATH` or `sqlite:PATH`; anything else
    /// without a scheme is a SQLite file path (what `--database` always took).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = |why: &str| StoreError::Url {
            url: redact(s),
            why: why.into(),
        };
        if s.starts_with("postgres://") || s.starts_with("postgresql://") {
            return Ok(Self::Postgres(s.to_string()));
        }
        let path = s
            .strip_prefix("sqlite://")
            .or_else(|| s.strip_prefix("sqlite:"))
            .unwrap_or(s);
        if path.is_empty() {
            return Err(bad("no file path"));
        }
        if let Some((scheme, _)) = path.split_once("://") {
            return Err(bad(&format!(
                "unknown scheme {scheme:?}: use sqlite://PATH or postgres://USER@HOST:PORT/DB"
            )));
        }
        Ok(Self::Sqlite(PathBuf::from(path)))
    }
}

/// A URL with its password replaced by `***`.
fn redact(url: &str) -> String {
    let Some((scheme, rest)) = url.split_once("://") else {
        return url.to_string();
    };
    match rest.split_once('@') {
        Some((user, host)) => match user.split_once(':') {
            Some((name, _)) => format!("{scheme}://{name}:***@{host}"),
            None => url.to_string(),
        },
        None => url.to_string(),
    }
}

impl std::fmt::Display for DatabaseUrl {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Sqlite(path) => write!(f, "sqlite://{}", path.display()),
            Self::Postgres(url) => f.write_str(&redact(url)),
        }
    }
}

impl std::fmt::Debug for DatabaseUrl {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "DatabaseUrl({self})")
    }
}

#[cfg(test)]
mod tests {
    use super::{Backend, DatabaseUrl};

    #[test]
    fn urls_name_their_backend_and_hide_the_password() {
        let pg: DatabaseUrl = "postgres://fracfit:secret@db:5432/fracfit"
            .parse()
            .expect("pg");
        assert_eq!(pg.backend(), Backend::Postgres);
        assert_eq!(pg.to_string(), "postgres://fracfit:***@db:5432/fracfit");
        let file: DatabaseUrl = "fracfit.db".parse().expect("bare path");
        assert_eq!(file, DatabaseUrl::Sqlite("fracfit.db".into()));
        let file: DatabaseUrl = "sqlite:///data/a?b.db".parse().expect("sqlite url");
        assert_eq!(file, DatabaseUrl::Sqlite("/data/a?b.db".into()));
        assert_eq!(file.sqlx_url(), "sqlite:///data/a%3Fb.db?mode=rwc");
        let err = "mysql://x".parse::<DatabaseUrl>().expect_err("mysql");
        assert!(err.to_string().contains("unknown scheme"), "{err}");
        assert!("sqlite://".parse::<DatabaseUrl>().is_err());
    }
}
