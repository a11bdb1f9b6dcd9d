//! The settings an evaluation runs its episodes in: a DMControl-GB mode (Fig. 8) or a
//! DrawerWorld table texture (Table A5). `eval.csv`'s `mode` column holds their names.

use simoun_envs::DistractionMode;
use simoun_envs::gym::TableTexture;

/// One setting of the evaluation envs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EvalSetting {
    /// DMControl-GB's colour or video setting of a DMControl task.
    Distraction(DistractionMode),
    /// The table texture of a DrawerWorld task.
    Texture(TableTexture),
}

impl EvalSetting {
    /// The name `eval.csv` logs (`train`, `video-hard`, `grid`, `fabric`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Self::Distraction(m) => m.name(),
            Self::Texture(t) => t.name(),
        }
    }

    /// The setting a logged name stands for.
    pub fn from_name(name: &str) -> Option<Self> {
        DistractionMode::from_name(name)
            .map(Self::Distraction)
            .or_else(|| {
                TableTexture::ALL
                    .into_iter()
                    .find(|t| t.name() == name)
                    .map(Self::Texture)
            })
    }
}

impl From<DistractionMode> for EvalSetting {
    fn from(mode: DistractionMode) -> Self {
        Self::Distraction(mode)
    }
}

impl From<TableTexture> for EvalSetting {
    fn from(texture: TableTexture) -> Self {
        Self::Texture(texture)
    }
}

impl std::fmt::Display for EvalSetting {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_do_not_collide() {
        let all: Vec<EvalSetting> = DistractionMode::ALL
            .into_iter()
            .map(EvalSetting::from)
            .chain(TableTexture::ALL.into_iter().map(EvalSetting::from))
            .collect();
        for s in &all {
            assert_eq!(EvalSetting::from_name(s.name()), Some(*s));
        }
        let mut names: Vec<&str> = all.iter().map(|s| s.name()).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), all.len());
        assert_eq!(EvalSetting::from_name("tbain"), None);
    }
}
