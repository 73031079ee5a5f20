//! Parsing what the user says or types into a command, in English and Mandarin.
//! Object names are kept as heard; matching them to entities is the grounding stage's job.

#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Command {
    Find { object: String },
    Stop,
    Pause,
    Resume,
    Repeat,
    DescribeSurroundings,
    /// "What does it feel like?": the target's tactile description again.
    DescribeTarget,
    /// Start the clock-direction tutorial.
    Tutorial,
    /// "That's not it": what the engine locked (and the hand may be on) is not the object asked
    /// for. It is ruled out and the search goes on.
    NotIt,
    /// "I can't feel it": told the hand is on it, the user feels nothing there. The object is
    /// still the one asked for (unlike "that's not it"): the hand is guided on.
    NotFelt,
    Unknown { text: String },
}

const FIND_PREFIXES_EN: &[&str] = &[
    "help me find", "can you find", "please find", "find me", "find", "where is", "where's", "locate",
    "look for", "take me to", "guide me to",
];
const FIND_PREFIXES_ZH: &[&str] = &["帮我找一下", "帮我找", "请帮我找", "我要找", "找一下", "寻找", "找", "在哪里", "在哪儿", "在哪"];
const ARTICLES_EN: &[&str] = &["the ", "a ", "an ", "my ", "our ", "some "];

/// Parse one utterance. Never fails: anything unrecognised is `Unknown`.
pub fn parse(text: &str) -> Command {
    let lower = text.trim().to_lowercase();
    let cleaned = lower.trim_end_matches(['.', '!', '?', '。', '！', '？']).trim();
    match cleaned {
        "stop" | "cancel" | "quit" | "停" | "停止" | "取消" => return Command::Stop,
        "tutorial" | "start the tutorial" | "start tutorial" | "start the clock tutorial" | "clock tutorial" | "practice"
        | "practise" | "teach me clock directions" | "教程" | "开始教程" | "练习" | "开始练习" | "钟点练习" => return Command::Tutorial,
        "pause" | "wait" | "hold on" | "暂停" | "等一下" => return Command::Pause,
        "resume" | "continue" | "go on" | "继续" | "恢复" => return Command::Resume,
        "repeat" | "again" | "say again" | "say that again" | "what" | "重复" | "再说一遍" => return Command::Repeat,
        "what is around me" | "what's around me" | "describe" | "describe the room" | "周围有什么" | "我周围有什么" => {
            return Command::DescribeSurroundings
        }
        "not it" | "that's not it" | "that is not it" | "this is not it" | "this isn't it" | "that isn't it" | "it's not this"
        | "wrong one" | "wrong object" | "the wrong one" | "not this one" | "not that one" | "不是这个" | "不是它" | "不是这个东西"
        | "这不是" | "找错了" | "不对" => return Command::NotIt,
        "i can't feel it" | "i cannot feel it" | "i can not feel it" | "can't feel it" | "i don't feel it" | "i do not feel it"
        | "i don't feel anything" | "i feel nothing" | "nothing there" | "there is nothing there" | "there's nothing there"
        | "it's not there" | "it is not there" | "i can't find it" | "i cannot find it" | "摸不到" | "我摸不到" | "没摸到"
        | "我没摸到" | "没有摸到" | "什么都没摸到" | "那里没有" => return Command::NotFelt,
        "describe it" | "describe the object" | "what does it feel like" | "what is it like" | "how does it feel" | "描述一下"
        | "它是什么样的" | "摸起来怎么样" => return Command::DescribeTarget,
        _ => {}
    }
    if let Some(object) = find_object_en(cleaned).or_else(|| find_object_zh(cleaned)) {
        if !object.is_empty() {
            return Command::Find { object };
        }
    }
    Command::Unknown { text: text.trim().to_string() }
}

fn find_object_en(s: &str) -> Option<String> {
    let rest = FIND_PREFIXES_EN.iter().find_map(|p| s.strip_prefix(p).filter(|r| r.starts_with(' ')))?;
    let mut object = rest.trim();
    for article in ARTICLES_EN {
        if let Some(stripped) = object.strip_prefix(article) {
            object = stripped.trim();
        }
    }
    Some(object.to_string())
}

fn find_object_zh(s: &str) -> Option<String> {
    // "帮我找保温杯" (prefix) or "保温杯在哪里" (suffix); "我的" (my) is dropped.
    let object = FIND_PREFIXES_ZH
        .iter()
        .find_map(|p| s.strip_prefix(p))
        .or_else(|| FIND_PREFIXES_ZH.iter().find_map(|p| s.strip_suffix(p)))?;
    let object = object.trim().trim_start_matches("我的").trim_start_matches('的').trim_end_matches('的');
    Some(object.trim().to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_find_in_both_languages() {
        assert_eq!(parse("Find the thermos cup."), Command::Find { object: "thermos cup".into() });
        assert_eq!(parse("where is my bottle"), Command::Find { object: "bottle".into() });
        assert_eq!(parse("帮我找保温杯"), Command::Find { object: "保温杯".into() });
        assert_eq!(parse("我的水瓶在哪里"), Command::Find { object: "水瓶".into() });
    }

    #[test]
    fn parses_control_words() {
        assert_eq!(parse("Stop"), Command::Stop);
        assert_eq!(parse("停"), Command::Stop);
        assert_eq!(parse("repeat"), Command::Repeat);
        assert_eq!(parse("暂停"), Command::Pause);
        assert_eq!(parse("That's not it."), Command::NotIt);
        assert_eq!(parse("wrong one"), Command::NotIt);
        assert_eq!(parse("不是这个"), Command::NotIt);
        assert_eq!(parse("I can't feel it."), Command::NotFelt);
        assert_eq!(parse("There's nothing there"), Command::NotFelt);
        assert_eq!(parse("我摸不到"), Command::NotFelt);
        assert_eq!(parse("find the one that is not it"), Command::Find { object: "one that is not it".into() });
        assert_eq!(parse("what is around me"), Command::DescribeSurroundings);
        assert_eq!(parse("Start the tutorial."), Command::Tutorial);
        assert_eq!(parse("开始教程"), Command::Tutorial);
    }

    #[test]
    fn unknown_and_empty_are_unknown() {
        assert_eq!(parse(""), Command::Unknown { text: String::new() });
        assert_eq!(parse("find"), Command::Unknown { text: "find".into() });
        assert!(matches!(parse("banana split"), Command::Unknown { .. }));
        // "finder" must not be read as "find er".
        assert!(matches!(parse("finder"), Command::Unknown { .. }));
    }
}
